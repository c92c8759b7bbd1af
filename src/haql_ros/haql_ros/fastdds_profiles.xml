<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profiles of the HAQL graph (haql_ros.node_main points FASTRTPS_DEFAULT_PROFILES_FILE here unless set).

  "service": the writer of every service's responses (rmw_fastrtps loads this profile by name for each service).
  Before a server sends a response, rmw_fastrtps waits up to the writer's reliability max_blocking_time for the
  client's response reader to be matched, and otherwise drops the response ("failed to send response (timeout):
  client will not receive response"). Fast DDS's default is 100 ms; a loaded 2-core machine can take longer to
  finish discovery after a client saw the service appear, so the first call of a fresh client went unanswered.
  5 s makes that first response wait for discovery instead of being lost.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="service">
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time>
            <sec>5</sec>
          </max_blocking_time>
        </reliability>
      </qos>
    </data_writer>
  </profiles>
</dds>

"""Shared ROS 2 plumbing of the HAQL stack.

Modules:
    node_main: the one ``main()`` pattern every node uses (:func:`run_node`).
    service: fast service calls (``executor.spin_once`` until the future is done).
    qos: QoS profiles of the stack and rosbag2-compatible QoS serialization.
    graph: readiness waits (subscriptions matched, services available).
    intake: take a subscription's queued messages in one go (one wake-up per burst).
    domain: per-run ``ROS_DOMAIN_ID`` allocation with cross-process locks.
    msgdefs: full message definitions in rosbag2's ``ros2msg`` format.
    mcap_writer: a ROS 2 profile MCAP writer (ROS-free).
    recorder: the recorder node (``ros2 run haql_ros recorder``).
    run: ``haql-ros2-run``, which resolves executables exactly like ``ros2 run``.
    bag_recover: rebuild a valid MCAP from a recorder file cut off by a hard kill.

Only ``node_main``, ``service``, ``qos`` and ``graph`` import rclpy.
"""

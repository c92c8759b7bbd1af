"""Shared ROS 2 plumbing of the HAQL stack.

Modules:
    node_main: the one ``main()`` pattern every node uses (:func:`run_node`).
    params: ROS parameters declared from a config table (:func:`declare_config`).
    service: fast service calls (``executor.spin_once`` until the future is done).
    qos: QoS profiles of the stack, rosbag2-compatible QoS serialization, the Fast DDS profile file.
    graph: readiness waits (subscriptions matched, services available).
    intake: take a subscription's queued messages in one go (one wake-up per burst).
    domain: per-run ``ROS_DOMAIN_ID`` allocation with cross-process locks.
    msgdefs: full message definitions in rosbag2's ``ros2msg`` format.
    mcap_writer: a ROS 2 profile MCAP writer (ROS-free).
    recorder: the recorder node (``ros2 run haql_ros recorder``).
    run: ``haql-ros2-run``, which resolves executables exactly like ``ros2 run``.
    bag_recover: rebuild a valid MCAP from a recorder file cut off by a hard kill.

``domain``, ``msgdefs``, ``mcap_writer``, ``run`` and ``bag_recover`` never import rclpy (tested in
tests/test_architecture.py); the others do.
"""

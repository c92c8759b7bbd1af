"""Domain isolation: two concurrent pairs on different ROS_DOMAIN_IDs only see their own messages."""

from std_msgs.msg import String


def test_two_domains_do_not_cross_talk(ros_factory):
    a, b = ros_factory("listener_a"), ros_factory("listener_b")
    assert a.domain_id != b.domain_id
    got_a = a.collect(String, "/isolation/chatter")
    got_b = b.collect(String, "/isolation/chatter")
    pa = a.run_helper("tagger.py", "A")
    pb = b.run_helper("tagger.py", "B")
    a.wait_until(lambda: len(got_a) >= 30, "30 messages in domain A", watch=[pa])
    b.wait_until(lambda: len(got_b) >= 30, "30 messages in domain B", watch=[pb])
    # Spin A once more while B's talker keeps publishing: still only A's messages.
    a.wait_until(lambda: len(got_a) >= 60, "60 messages in domain A", watch=[pa, pb])
    assert {m.data.split()[0] for m in got_a} == {"A"}
    assert {m.data.split()[0] for m in got_b} == {"B"}
    assert a.node.count_publishers("/isolation/chatter") == 1
    assert b.node.count_publishers("/isolation/chatter") == 1

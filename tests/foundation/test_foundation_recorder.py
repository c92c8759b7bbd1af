"""The MCAP recorder: ROS 2 profile as rosbag2 writes it, clean stop on SIGINT, recovery after SIGKILL."""

import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

from foundation import msggen

N = 150


def _recorder(ros, out: Path, *params: str, all_topics: bool = False):
    select = (
        ["-p", "exclude:=/rosout|/parameter_events"]
        if all_topics
        else ["-p", "topics:=[" + ",".join(msggen.STREAMS) + "]"]
    )
    args = ["--ros-args", "-p", f"output:={out}", *select, *sum((["-p", p] for p in params), [])]
    return ros.run("haql_ros", "recorder", *args)


def _msg_file_text(type_name: str) -> str:
    pkg, ns, name = (
        type_name.split("/")
        if type_name.count("/") == 2
        else (*type_name.split("/")[:1], "msg", type_name.split("/")[1])
    )
    return (Path(get_package_share_directory(pkg)) / ns / f"{name}.msg").read_text()


def _check_definition(schema_name: str, data: bytes) -> None:
    """Schema text = root .msg + every nested .msg, each after 80 '=' and 'MSG: pkg/Type'."""
    text = data.decode()
    delimiter = "\n" + "=" * 80 + "\n"
    blocks = text.split(delimiter)
    assert blocks[0] == _msg_file_text(schema_name)
    nested = {}
    for block in blocks[1:]:
        head, _, body = block.partition("\n")
        assert head.startswith("MSG: ")
        nested[head[5:]] = body
    for dep, body in nested.items():
        assert body == _msg_file_text(dep)
    if schema_name != "std_msgs/msg/String":
        assert {"std_msgs/Header", "builtin_interfaces/Time"} <= set(nested)


def _last_chunk_offset(data: bytes) -> int:
    """Byte offset of the last complete Chunk record (opcode 0x06), walking the record framing."""
    pos, last = 8, None
    while pos + 9 <= len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if pos + 9 + length > len(data):
            break
        if opcode == 0x06:
            last = pos
        pos += 9 + length
    assert last is not None
    return last


@pytest.mark.parametrize(
    "stop_signal, all_topics, batch_period",
    [(signal.SIGINT, False, 0.01), (signal.SIGTERM, True, 0.0)],
    ids=["SIGINT-topic-list-batched", "SIGTERM-all-topics-unbatched"],
)
def test_recorder_stop_writes_complete_ros2_profile_file(ros, tmp_path, stop_signal, all_topics, batch_period):
    out = tmp_path / "run.mcap"
    rec = _recorder(ros, out, f"batch_period:={batch_period}", all_topics=all_topics)
    talker = ros.run_helper("talker.py", str(N), "2000")
    assert talker.wait(timeout=120) == 0, talker.log()
    assert rec.stop(stop_signal) == 0, rec.log()
    assert f"wrote {4 * N} messages" in rec.log()

    with open(out, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 4 * N
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(msggen.STREAMS)
        for topic, (_, type_name, qos) in msggen.STREAMS.items():
            ch = channels[topic]
            schema = summary.schemas[ch.schema_id]
            assert (ch.message_encoding, schema.name, schema.encoding) == ("cdr", type_name, "ros2msg")
            _check_definition(type_name, schema.data)
            offered = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert len(offered) == 1
            assert offered[0]["reliability"] == qos.reliability.name.lower() == "reliable"
            assert offered[0]["durability"] == qos.durability.name.lower()
            assert offered[0]["durability"] == ("transient_local" if topic == "/test/steps" else "volatile")
            assert offered[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert (
            meta
            and yaml.safe_load(meta[0].metadata["serialized_metadata"])["rosbag2_bagfile_information"]["message_count"]
            == 4 * N
        )

    by_topic = {t: [] for t in msggen.STREAMS}
    for m in read_ros2_messages(str(out)):
        by_topic[m.channel.topic].append(m)
        # log time = DDS receive time (system clock), never before the publisher's source time
        assert m.log_time_ns >= m.publish_time_ns > 0
    for topic, msgs in by_topic.items():
        assert [msggen.plain(m.ros_msg) for m in msgs] == [msggen.plain(msggen.message(topic, i)) for i in range(N)], (
            topic
        )


def test_recorder_sigkill_leaves_recoverable_chunks(ros, tmp_path):
    out = tmp_path / "killed.mcap"
    # chunk_size 1: every message closes its chunk, so after the talker is acknowledged and the
    # recorder has written them, all messages sit in finished chunks.
    rec = _recorder(ros, out, "chunk_size:=1", "flush_period:=0.0")
    talker = ros.run_helper("talker.py", "40", "1000")
    assert talker.wait(timeout=120) == 0, talker.log()
    from haql_ros.bag_recover import read_intact

    from haql_ros.mcap_writer import partial_path

    final, out = out, partial_path(out, rec.pid)  # the recorder writes <out>.<pid>.part until a clean close
    ros.wait_until(
        lambda: out.exists() and len(read_intact(out).messages) == 4 * 40,
        "160 messages in finished chunks",
        watch=[rec],
    )
    rec.send_signal(signal.SIGKILL)
    assert rec.wait(timeout=10) == -signal.SIGKILL
    assert not final.exists()  # never a half-file under the final name

    with open(out, "rb") as fh, pytest.raises(McapError):
        make_reader(fh).get_summary()  # no footer: the file really was cut off

    # A kill in the middle of a chunk write: cut the file inside its last chunk record.
    data = out.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: _last_chunk_offset(data) + 20])
    for src, expected in ((out, 40), (cut, 39)):
        fixed = src.with_suffix(".fixed.mcap")
        res = subprocess.run(
            ["haql-bag-recover", str(src), str(fixed)], capture_output=True, text=True, env=ros.env, timeout=60
        )
        assert res.returncode == 0, res.stderr
        counts = {t: [] for t in msggen.STREAMS}
        for m in read_ros2_messages(str(fixed)):
            counts[m.channel.topic].append(msggen.plain(m.ros_msg))
        total = sum(len(v) for v in counts.values())
        assert total == (4 * 40 if src == out else 4 * 40 - 1)
        for topic, msgs in counts.items():
            assert msgs == [msggen.plain(msggen.message(topic, i)) for i in range(len(msgs))]
            assert len(msgs) >= expected


@pytest.mark.parametrize(
    "param, name", [("compression:=brotli", "compression"), ("batch_period:=-0.5", "batch_period")]
)
def test_recorder_bad_parameter_is_a_one_line_error(ros, tmp_path, param, name):
    rec = ros.run("haql_ros", "recorder", "--ros-args", "-p", param, "-p", f"output:={tmp_path / 'x.mcap'}")
    assert rec.wait(timeout=30) == 2
    log = rec.log().strip().splitlines()
    assert log[-1].startswith(f"recorder: error: parameter {name}") and "Traceback" not in rec.log()

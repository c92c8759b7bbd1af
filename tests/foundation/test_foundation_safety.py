"""Issue 17 for the shared plumbing: the recorder never overwrites, refuses bad parameters in one line, and the
one node main refuses malformed --ros-args; haql-bag-recover completes a recorder's .part file."""

import os
import signal
import subprocess

import pytest

pytest.importorskip("rclpy")

from ros_harness import assert_refused


def test_recorder_refuses_an_existing_output_and_leaves_it_byte_for_byte(ros, tmp_path):
    out = tmp_path / "old.mcap"
    payload = os.urandom(885)
    out.write_bytes(payload)
    rec = ros.run("haql_ros", "recorder", "--ros-args", "-p", f"output:={out}")
    assert rec.wait(timeout=30) == 2
    lines = [s for s in rec.log().splitlines() if s.strip()]
    assert len(lines) == 1 and str(out) in lines[0] and "overwrite" in lines[0], rec.log()
    assert out.read_bytes() == payload and sorted(p.name for p in tmp_path.iterdir()) == ["logs0", "old.mcap"]


def test_recorder_with_overwrite_replaces_the_file_only_when_it_closes(ros, tmp_path):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"old")
    rec = ros.run(
        "haql_ros",
        "recorder",
        "--ros-args",
        "-p",
        f"output:={out}",
        "-p",
        "overwrite:=true",
        "-p",
        "topics:=[/nothing]",
    )
    from haql_ros.mcap_writer import partial_path

    ros.wait_until(lambda: partial_path(out, rec.pid).exists(), "the .part file", watch=[rec])
    assert out.read_bytes() == b"old"  # still the old file while recording
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(timeout=30) == 0, rec.log()
    assert out.read_bytes()[:5] == b"\x89MCAP" and not partial_path(out, rec.pid).exists()


def test_two_writers_never_replace_each_other(tmp_path):
    from haql_ros.mcap_writer import Ros2McapWriter

    out = tmp_path / "same.mcap"
    a = Ros2McapWriter(out)
    os.replace(a.part, a.part.with_name("a.part"))  # one process here: give each writer its own temporary file
    a.part = a.part.with_name("a.part")
    b = Ros2McapWriter(out)  # both record at once
    a.close()
    first = out.read_bytes()
    with pytest.raises(FileExistsError, match="kept as"):
        b.close()
    assert out.read_bytes() == first


def test_recorder_refuses_bad_parameters_in_one_line(ros, tmp_path):
    out = f"output:={tmp_path / 'x.mcap'}"
    assert_refused(
        [
            (["recorder", "--ros-args", "-p", out, "-p", "foo:=1"], "foo"),
            (["recorder", "--ros-args", "-p", out, "-p", "flush_period:=nan"], "flush_period"),
            (["recorder", "--ros-args", "-p", out, "-p", "qos_depth:=0"], "qos_depth"),
            (["recorder", "--ros-args", "-p", "seed"], "--ros-args"),
            (["recorder", "--ros-args", "--bogus"], "--bogus"),
        ],
        env=ros.env,
    )
    assert not list(tmp_path.glob("x.mcap*"))


def test_bag_recover_completes_a_part_file_under_its_final_name_and_never_overwrites(tmp_path):
    from haql_ros.mcap_writer import Ros2McapWriter

    w = Ros2McapWriter(tmp_path / "run.mcap", chunk_size=1)
    t = w.add_topic("/a", "std_msgs/msg/String")
    for i in range(5):
        w.write(t, b"\x00\x01\x00\x00\x02\x00\x00\x00x\x00", 10 + i, 10 + i)
    w.flush()
    part = w.part  # "crash": never closed
    r = subprocess.run(["haql-bag-recover", str(part)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run.mcap").read_bytes()[:5] == b"\x89MCAP"
    before = (tmp_path / "run.mcap").read_bytes()
    r = subprocess.run(
        ["haql-bag-recover", str(part), str(tmp_path / "run.mcap")], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "exists" in r.stderr and (tmp_path / "run.mcap").read_bytes() == before
    (tmp_path / "blocker").write_text("x")
    r = subprocess.run(
        ["haql-bag-recover", str(part), str(tmp_path / "blocker" / "x.mcap")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "not a directory" in r.stderr and "Traceback" not in r.stderr
    assert len([s for s in r.stderr.splitlines() if s.strip()]) == 1

"""Process helpers of the robot tests: descendants, liveness, killing a run's process and waiting for the end."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path


def descendants(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (Linux ``/proc/<pid>/task/*/children``)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                continue
            for c in kids:
                if c not in out:
                    out.add(c)
                    todo.append(c)
    return out


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@contextmanager
def started(cmd: list[str], **popen_kwargs):
    """``subprocess.Popen(cmd)``; killed (with its process group's leader) if still running at the end."""
    proc = subprocess.Popen(cmd, **popen_kwargs)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def kill_parent_and_list_survivors(proc: subprocess.Popen, children: set[int], wait: float) -> list[int]:
    """SIGKILL ``proc``; return the ``children`` still alive ``wait`` s later (then SIGKILL them too)."""
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(alive(p) for p in children):
            time.sleep(0.2)
        return [p for p in children if alive(p)]
    finally:
        for p in children:
            if alive(p):
                os.kill(p, signal.SIGKILL)


def kill_child_and_finish(proc: subprocess.Popen, victim: int, timeout: float = 90.0) -> tuple[str, str]:
    """SIGKILL the node ``victim`` of the run ``proc``; return the run's (stdout, stderr) once it ended."""
    os.kill(victim, signal.SIGKILL)
    return proc.communicate(timeout=timeout)

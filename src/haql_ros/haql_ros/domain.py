"""Per-run ROS domain ids that never collide, even across concurrent test runs.

Every test and every parallel experiment gets its own ``ROS_DOMAIN_ID`` (issue 2). A domain id
is claimed by holding an exclusive ``flock`` on ``<lock_dir>/<id>.lock``; the lock dies with the
process, so a crashed run never leaks its id.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path
from typing import Optional

#: Fast DDS on Linux supports domain ids 0..232; 0 (the default) is left to interactive use.
DOMAIN_MIN, DOMAIN_MAX = 1, 232
DEFAULT_LOCK_DIR = Path(tempfile.gettempdir()) / "haql_ros_domains"


class DomainLease:
    """A claimed domain id; release with :meth:`release` or use as a context manager."""

    def __init__(self, domain_id: int, fd: int, path: Path) -> None:
        self.domain_id = domain_id
        self._fd: Optional[int] = fd
        self._path = path

    def release(self) -> None:
        """Give the domain id back."""
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:  # pragma: no cover - safety net
        self.release()


def claim_domain_id(lock_dir: Path = DEFAULT_LOCK_DIR, rng: Optional[random.Random] = None) -> DomainLease:
    """Claim a free domain id in [DOMAIN_MIN, DOMAIN_MAX] (random start, then linear probing).

    Raises:
        RuntimeError: every domain id is held by another process.
    """
    lock_dir.mkdir(parents=True, exist_ok=True)
    rng = rng or random.Random()  # the choice only needs to avoid collisions, not to be reproducible
    span = DOMAIN_MAX - DOMAIN_MIN + 1
    start = rng.randrange(span)
    for k in range(span):
        domain_id = DOMAIN_MIN + (start + k) % span
        path = lock_dir / f"{domain_id}.lock"
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return DomainLease(domain_id, fd, path)
    raise RuntimeError(f"no free ROS domain id in {DOMAIN_MIN}..{DOMAIN_MAX} (locks in {lock_dir})")

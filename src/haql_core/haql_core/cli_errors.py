"""The one error wrapper of every HAQL command-line tool's ``main()`` (ROS-free, lowest package).

``@cli_main("haql-analyze")`` on a ``main(argv=None) -> int`` turns what escapes it into one line on stderr:

* file-system faults (``OSError``: permission denied, not a directory, no space left, read-only file
  system, ...) -> ``tool: error: PATH: problem; fix`` and exit code 2;
* a closed stdout (``tool ... | head``) -> quiet exit 1;
* any other exception -> ``tool: error: Type: message`` and exit code 1 (``HAQL_TRACEBACK=1`` prints the
  traceback as well).

``KeyboardInterrupt`` and ``SystemExit`` pass through (each tool reports its own interruption).
"""

from __future__ import annotations

import errno
import functools
import os
import sys
import traceback
from typing import Callable

__all__ = ["cli_main", "die_with_parent", "os_error_message"]

_FIXES = {
    errno.EACCES: "permission denied; choose a writable location or fix the permissions",
    errno.EPERM: "operation not permitted; choose another location or fix the permissions",
    errno.ENOTDIR: "a component of the path is a file, not a directory; choose another path",
    errno.EISDIR: "is a directory; give a file name",
    errno.ENOSPC: "no space left on the device; free some space or write elsewhere",
    errno.EDQUOT: "disk quota exceeded; free some space or write elsewhere",
    errno.EROFS: "read-only file system; write elsewhere",
    errno.ENOENT: "no such file or directory",
    errno.EEXIST: "already exists; choose another name",
}


def os_error_message(exc: OSError) -> str:
    """One line for a file-system fault: the path(s), the problem and the fix."""
    what = _FIXES.get(exc.errno or 0, exc.strerror or str(exc) or type(exc).__name__)
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {what}" if paths else what


def cli_main(prog: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorator: ``main`` with the one-line error handling of the module docstring."""

    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapped(*args, **kwargs) -> int:
            try:
                return main(*args, **kwargs)
            except BrokenPipeError:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())  # the flush at interpreter exit must not fail again
                return 1
            except OSError as exc:
                print(f"{prog}: error: {os_error_message(exc)}", file=sys.stderr, flush=True)
                return 2
            except MemoryError:
                print(f"{prog}: error: out of memory (use a smaller input)", file=sys.stderr, flush=True)
                return 1
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, no traceback
                text = str(exc).splitlines()[0] if str(exc) else ""
                print(
                    f"{prog}: error: {type(exc).__name__}: {text} (HAQL_TRACEBACK=1 shows the traceback)",
                    file=sys.stderr,
                    flush=True,
                )
                if os.environ.get("HAQL_TRACEBACK"):
                    traceback.print_exc()
                return 1

        return wrapped

    return wrap


_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = 15, parent: int | None = None) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent dies (``prctl(PR_SET_PDEATHSIG)``).

    Usable as a ``subprocess.Popen`` ``preexec_fn`` and as a ``multiprocessing`` pool initializer. If the
    parent is already gone (it died before the call), the signal is sent at once. Returns False where
    ``prctl`` is not available (not Linux). ``parent``: the expected parent pid (taken before the fork
    closes the race of a parent dying between fork and this call); default the current parent.
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    parent = os.getppid() if parent is None else parent
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent:
        os.kill(os.getpid(), sig)
    return True

"""``haql-ros2-run <pkg> <exe> [args...]``: start an executable exactly the way ``ros2 run`` does.

Resolution as ros2run: ``ament_index_python.get_package_prefix(pkg)`` → ``<prefix>/lib/<pkg>/<exe>``
(an executable file). All further arguments, ``--ros-args ...`` included, pass through unchanged;
the process is replaced (``exec``), so signals reach the node directly and its exit code is ours.
A wrong package or executable name prints a one-line error (listing the package's executables)
and exits 2. ``--prefix 'CMD ARGS'`` runs the executable under a wrapper, as ``ros2 run --prefix``.
"""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path
from typing import List, Optional

from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from haql_core.cli_errors import cli_main


class ResolveError(LookupError):
    """The package or executable does not exist; the message says which and lists the options."""


def list_executables(package: str) -> List[str]:
    """Executables of ``package`` (files in ``<prefix>/lib/<pkg>`` with the executable bit), sorted."""
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError) as exc:
        raise ResolveError(f"package '{package}' not found (not in AMENT_PREFIX_PATH)") from exc
    lib = Path(prefix) / "lib" / package
    if not lib.is_dir():
        return []
    return sorted(p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK))


def resolve_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package`` as ``ros2 run`` finds it.

    Raises:
        ResolveError: unknown package, or no such executable (the message lists the available ones).
    """
    available = list_executables(package)
    if executable in available:
        return Path(get_package_prefix(package)) / "lib" / package / executable
    listing = ", ".join(available) if available else "none"
    raise ResolveError(f"no executable '{executable}' in package '{package}'; available: {listing}")


@cli_main("haql-ros2-run")
def main(argv: Optional[List[str]] = None) -> int:
    """Console entry point ``haql-ros2-run``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    prefix: List[str] = []
    if argv and argv[0].startswith("--prefix"):
        if argv[0] == "--prefix" and len(argv) > 1:
            prefix, argv = shlex.split(argv[1]), argv[2:]
        elif argv[0].startswith("--prefix="):
            prefix, argv = shlex.split(argv[0].split("=", 1)[1]), argv[1:]
    if len(argv) == 1 and argv[0] not in ("-h", "--help"):
        try:
            names = list_executables(argv[0])
        except ResolveError as exc:
            print(f"haql-ros2-run: error: {exc}", file=sys.stderr)
            return 2
        print(
            f"haql-ros2-run: error: no executable given; package '{argv[0]}' has: {', '.join(names) or 'none'}",
            file=sys.stderr,
        )
        return 2
    if len(argv) < 2 or argv[0] in ("-h", "--help"):
        print(
            "usage: haql-ros2-run [--prefix 'CMD'] <package> <executable> [args...]",
            file=sys.stderr if len(argv) < 1 else sys.stdout,
        )
        return 2 if not argv else 0
    package, executable, rest = argv[0], argv[1], argv[2:]
    try:
        path = resolve_executable(package, executable)
    except ResolveError as exc:
        print(f"haql-ros2-run: error: {exc}", file=sys.stderr)
        return 2
    cmd = prefix + [str(path)] + rest
    sys.stdout.flush()
    sys.stderr.flush()
    os.execvp(cmd[0], cmd)
    return 127  # pragma: no cover - exec does not return


if __name__ == "__main__":
    sys.exit(main())

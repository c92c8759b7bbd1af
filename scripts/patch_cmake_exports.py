"""Point the ROS wheels' exported CMake files at this machine's Python and numpy include dirs.

The PyPI ROS wheels were built in a manylinux image: their
``<venv>/share/*/cmake/*Export.cmake`` files name
``/opt/python/cp311-cp311/include/python3.11`` and a numpy include dir under that
prefix. Those paths do not exist here, and CMake refuses to configure a target that
links an imported target with a missing include directory, so ``rosidl_generate_interfaces``
fails. This script checks, rewrites and verifies, printing what it did.

Usage: python scripts/patch_cmake_exports.py [--check]   (exit 0 ok, 1 unpatched paths remain)
"""

from __future__ import annotations

import glob
import os
import sys
import sysconfig

BAD_PREFIX = "/opt/python/cp311-cp311"


def local_include_dirs() -> dict[str, str]:
    """Map each manylinux include dir to the local equivalent."""
    import numpy

    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    for path in (py_inc, np_inc):
        if not os.path.isdir(path):
            sys.exit(f"patch_cmake_exports: local include dir {path} does not exist")
    return {
        f"{BAD_PREFIX}/lib/python3.11/site-packages/numpy/_core/include": np_inc,
        f"{BAD_PREFIX}/include/python3.11": py_inc,
    }


def main() -> int:
    check_only = "--check" in sys.argv[1:]
    files = sorted(glob.glob(os.path.join(sys.prefix, "share", "*", "cmake", "*Export.cmake")))
    bad = [f for f in files if BAD_PREFIX in open(f, encoding="utf-8").read()]
    if not bad:
        print(f"cmake exports: {len(files)} *Export.cmake files checked, no {BAD_PREFIX} paths")
        return 0
    if check_only:
        print(f"cmake exports: {len(bad)} files still name {BAD_PREFIX}")
        return 1
    mapping = local_include_dirs()
    for path in bad:
        text = open(path, encoding="utf-8").read()
        for old, new in mapping.items():
            text = text.replace(old, new)
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(f"cmake exports: patched {os.path.relpath(path, sys.prefix)}")
    for old, new in mapping.items():
        print(f"cmake exports:   {old} -> {new}")
    left = [f for f in files if BAD_PREFIX in open(f, encoding="utf-8").read()]
    if left:
        for f in left:
            print(f"cmake exports: ERROR unpatched {BAD_PREFIX} path remains in {f}", file=sys.stderr)
        return 1
    print(f"cmake exports: verified, no {BAD_PREFIX} path left in {len(files)} files")
    return 0


if __name__ == "__main__":
    sys.exit(main())

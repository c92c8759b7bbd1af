"""Complete message definitions in rosbag2's ``ros2msg`` (or ``ros2idl``) encoding.

Re-implements rosbag2_cpp's ``LocalMessageDefinitionSource::get_full_text`` so our MCAP
schemas are byte-for-byte what ``ros2 bag record`` writes: the root ``.msg`` text first, then
every dependency (found by the same field-type regex, visited in sorted order, depth first,
each once) preceded by a line of 80 ``=`` and ``MSG: <type as written>``. The ``.msg`` files
are looked up as ``<share of pkg>/msg/<Type>.msg`` via the ament index. If any ``.msg`` is
missing the whole definition falls back to ``.idl`` files (encoding ``ros2idl``).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Set, Tuple

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

DELIMITER = "=" * 80 + "\n"
MAX_DEPTH = 50
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    }
)
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TWO = re.compile(rf"^({_NAME})/({_NAME})$")
_THREE = re.compile(rf"^({_NAME})/({_NAME})/({_NAME})$")


class DefinitionNotFound(LookupError):
    """A ``.msg``/``.idl`` file of a type (or its package) is not installed."""


def _split_type(type_name: str) -> Tuple[str, str, str]:
    m = _TWO.match(type_name)
    if m:
        return m.group(1), "msg", m.group(2)
    m = _THREE.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    raise ValueError(f"invalid ROS type name {type_name!r} (expected pkg/msg/Type or pkg/Type)")


@lru_cache(maxsize=None)
def _load(type_name: str, fmt: str) -> Tuple[str, Tuple[str, ...]]:
    """Text of one definition file and its dependencies (sorted, as std::set)."""
    pkg, ns, name = _split_type(type_name)
    try:
        share = get_package_share_directory(pkg)
    except (PackageNotFoundError, ValueError) as exc:
        raise DefinitionNotFound(type_name) from exc
    path = Path(share) / ns / f"{name}.{fmt}"
    if not path.is_file():
        raise DefinitionNotFound(type_name)
    text = path.read_text(encoding="utf-8")
    deps: Set[str] = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{pkg}/{t}")
    else:
        deps.update(m.group(1) for m in _IDL_INCLUDE.finditer(text))
    return text, tuple(sorted(deps))


def _full_text(root: str, fmt: str) -> str:
    seen: Set[str] = set()
    label = "MSG: " if fmt == "msg" else "IDL: "

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise RuntimeError(f"reached max recursion depth resolving definition of {root}")
        text, deps = _load(type_name, fmt)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out.append("\n" + DELIMITER + label + dep + "\n" + append(dep, depth - 1))
        return "".join(out)

    body = append(root, MAX_DEPTH)
    if fmt == "idl":
        body = DELIMITER + label + root + "\n" + body
    return body


@lru_cache(maxsize=None)
def full_definition(type_name: str) -> Tuple[str, str]:
    """Return ``(encoding, text)`` of the complete definition of ``type_name`` (``pkg/msg/Type``).

    Raises:
        DefinitionNotFound: neither ``.msg`` nor ``.idl`` files are installed for the type
            or one of its dependencies.
    """
    try:
        return "ros2msg", _full_text(type_name, "msg")
    except DefinitionNotFound:
        return "ros2idl", _full_text(type_name, "idl")

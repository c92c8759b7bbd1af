"""One validation path for every parameter of every node and CLI (ROS-free).

A parameter is a :class:`Param` (default, description, range, choices, read-only); a config dataclass describes
each field with :func:`config_field`, which puts its ``Param`` in the field's metadata, and
:func:`params_from_dataclass` reads them back as a ``{name: Param}`` table. :func:`check_values`
checks a ``{name: value}`` mapping against a ``{name: Param}`` table: unknown (misspelt) names, types (an int
where the field is a float is coerced, so ``alpha:=1`` works; bools and strings are never numbers),
finiteness (NaN and inf are refused), ranges and choices. Cross-field rules stay in each config class's
constructor; :func:`build_config` runs both and turns any refusal into one :class:`ParamError` line.

Used by :func:`haql_ros.params.declare_config` (the nodes), ``haql-launch --set`` and the in-process
CLIs (:func:`add_config_arguments`), so every entry point refuses the same bad value with the same message
before any work starts.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

__all__ = [
    "Param",
    "ParamError",
    "add_config_arguments",
    "build_config",
    "check_fields",
    "check_values",
    "config_field",
    "config_values",
    "describe",
    "params_from_dataclass",
    "parse_assignment",
]


class ParamError(ValueError):
    """A bad parameter name or value; the message is one line naming the parameter."""


@dataclass(frozen=True)
class Param:
    """One parameter: its default (which fixes its type), description and valid values.

    Attributes:
        default: default value; its type is the parameter's type (bool, int, float, str, list of float/str).
        doc: one-line description.
        lo, hi: inclusive bounds of a number (None = unbounded on that side).
        choices: allowed values (of a string or a number).
        read_only: fixed when the node starts.
        lo_open, hi_open: ``lo`` / ``hi`` itself is excluded.
    """

    default: Any
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    read_only: bool = True
    lo_open: bool = False
    hi_open: bool = False

    @property
    def kind(self) -> type:
        """The parameter's type (``list`` for arrays)."""
        return list if isinstance(self.default, (list, tuple)) else type(self.default)

    def range_text(self) -> str:
        """``[lo, hi]`` as text ('' when unbounded)."""
        if self.lo is None and self.hi is None:
            return ""
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{left}{lo}, {hi}{right}"

    def check(self, name: str, value: Any) -> Any:
        """Return ``value`` coerced to the parameter's type, or raise :class:`ParamError` naming ``name``."""
        kind = self.kind
        if kind is list:
            return self._check_list(name, value)
        if kind is bool:
            if not isinstance(value, bool):
                raise ParamError(f"parameter {name}: expected true or false, got {value!r}")
            return value
        if kind in (int, float):
            value = self._number(name, value, kind)
            self._check_range(name, value)
        elif not isinstance(value, str):
            raise ParamError(f"parameter {name}: expected a string, got {value!r}")
        if self.choices and value not in self.choices:
            raise ParamError(f"parameter {name}: {value!r} is not one of {', '.join(map(str, self.choices))}")
        return value

    def _number(self, name: str, value: Any, kind: type):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ParamError(f"parameter {name}: expected {'an integer' if kind is int else 'a number'}, got {value!r}")
        if kind is int:
            if not isinstance(value, numbers.Integral):
                raise ParamError(f"parameter {name}: expected an integer, got {value!r}")
            return int(value)
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f"parameter {name}: must be finite, got {value}")
        return value

    def _check_range(self, name: str, value) -> None:
        too_low = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        too_high = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if too_low or too_high:
            raise ParamError(f"parameter {name}: {value} outside {self.range_text()}")

    def _check_list(self, name: str, value: Any) -> list:
        if not isinstance(value, (list, tuple)):
            raise ParamError(f"parameter {name}: expected a list, got {value!r}")
        item = type(self.default[0]) if self.default else str
        out = []
        for v in value:
            if item is float:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                    raise ParamError(f"parameter {name}: expected finite numbers, got {v!r}")
                out.append(float(v))
            elif not isinstance(v, item):
                raise ParamError(f"parameter {name}: expected {item.__name__} items, got {v!r}")
            else:
                out.append(v)
        return out


def check_values(table: Mapping[str, Param], values: Mapping[str, Any], ignore: Iterable[str] = ()) -> dict:
    """Check ``values`` against ``table``; return every parameter's value (defaults filled in, coerced).

    Raises:
        ParamError: an unknown name (names the known ones) or a bad value (names the parameter).
    """
    unknown = sorted(set(values) - set(table) - set(ignore))
    if unknown:
        raise ParamError(f"unknown parameter(s): {', '.join(unknown)} (known: {', '.join(table)})")
    return {name: p.check(name, values[name]) if name in values else p.default for name, p in table.items()}


def config_field(
    default: Any,
    doc: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    choices: tuple | None = None,
    read_only: bool = True,
    lo_open: bool = False,
    hi_open: bool = False,
) -> Any:
    """A dataclass field described by a :class:`Param` (in ``metadata["param"]``).

    The one way a config dataclass documents a field (description, range, choices, read-only) for its node
    and its CLIs.
    """
    param = Param(default, doc, lo, hi, choices, read_only, lo_open, hi_open)
    return dataclasses.field(default=default, metadata={"param": param})


@functools.cache
def _dataclass_table(cls) -> dict[str, Param]:
    table = {}
    for f in dataclasses.fields(cls):
        if "param" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} is not described by haql_core.params.config_field")
        table[f.name] = f.metadata["param"]
    return table


def params_from_dataclass(cls) -> dict[str, Param]:
    """The ``{name: Param}`` table of a config dataclass whose fields are :func:`config_field` s."""
    return dict(_dataclass_table(cls))


def describe(cls) -> dict[str, dict]:
    """``{field: {"doc", "range", "read_only", "choices", "default", "type"}}`` of a config dataclass."""
    return {
        name: {
            "doc": p.doc,
            "range": (p.lo, p.hi),
            "read_only": p.read_only,
            "choices": p.choices,
            "default": p.default,
            "type": p.kind,
        }
        for name, p in params_from_dataclass(cls).items()
    }


def check_fields(obj, table: Mapping[str, Param]) -> None:
    """Check every field of a config object against ``table`` (for ``__post_init__``); raises :class:`ParamError`."""
    for name, p in table.items():
        p.check(name, getattr(obj, name))


def build_config(
    cls: Callable, table: Mapping[str, Param], values: Mapping[str, Any], ignore: Iterable[str] = ()
) -> Any:
    """``cls(**checked values)`` for the dataclass fields of ``table``; any refusal is one :class:`ParamError`."""
    checked = check_values(table, values, ignore)
    names = {f.name for f in dataclasses.fields(cls)}
    try:
        return cls(**{k: v for k, v in checked.items() if k in names})
    except (ValueError, TypeError, RuntimeError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParamError(text if text.startswith("parameter") else f"parameter {text}") from None


def parse_assignment(text: str, option: str = "--set") -> tuple[str, Any]:
    """``NAME=VALUE`` (or ``NAME:=VALUE``) -> ``(name, value)``, VALUE typed as ROS types ``-p`` values (YAML)."""
    import yaml

    name, sep, raw = text.partition(":=") if ":=" in text else text.partition("=")
    if not sep or not name:
        raise ParamError(f"{option} {text!r}: expected NAME=VALUE")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    if value is None:
        value = raw
    if isinstance(value, str):
        try:
            value = float(value)  # nan, inf: refused as numbers ("must be finite"), not as strings
        except ValueError:
            pass
    return name.strip(), value


def _flag(name: str) -> str:
    """The command-line flag of a parameter: ``max_steps`` -> ``--max-steps`` (one spelling in every CLI)."""
    return "--" + name.replace("_", "-")


def add_config_arguments(parser, config, exclude: Iterable[str] = ()) -> None:
    """Add one ``--field-name`` flag per field of a :func:`config_field` dataclass (or ``{name: Param}`` table).

    Each flag has the field's default and its description as help; values are checked later by
    :func:`build_config` (one-line errors), not by argparse. Bool and list fields get no flag.
    """
    table = params_from_dataclass(config) if dataclasses.is_dataclass(config) else config
    for name, p in table.items():
        if name in exclude or p.kind not in (int, float, str):
            continue
        limits = f"; {p.range_text()}" if p.range_text() else ""
        limits += f"; one of {', '.join(map(str, p.choices))}" if p.choices else ""
        metavar = {int: "N", float: "X", str: "TEXT"}[p.kind]
        parser.add_argument(
            _flag(name),
            dest=name,
            type=p.kind,
            default=p.default,
            metavar=metavar,
            help=f"{p.doc} (default {p.default!r}{limits})".replace("%", "%%"),
        )


def config_values(args, config, exclude: Iterable[str] = ()) -> dict[str, Any]:
    """``{field: value}`` of the flags :func:`add_config_arguments` added to ``args`` (an argparse namespace)."""
    table = params_from_dataclass(config) if dataclasses.is_dataclass(config) else config
    return {name: getattr(args, name) for name in table if name not in exclude and hasattr(args, name)}

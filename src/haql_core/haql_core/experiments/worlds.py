"""The maps of the grid-world experiments (Bianchi et al. (2008), Sec. 6.2, Figs 10, 13), shipped as package data."""

from __future__ import annotations

from importlib import resources

from haql_core.gridworld import GridWorld

__all__ = ["ROOM_CONFIGS", "load_world", "map_names", "map_text"]

ROOM_CONFIGS = tuple(f"room_{k}" for k in range(1, 10))
"""The nine room configurations of Sec. 6.2.1 (Fig 10), goal in the upper-left corner."""


def map_names() -> list[str]:
    """Names (without ``.txt``) of every shipped map."""
    root = resources.files(__package__) / "maps"
    return sorted(p.name[:-4] for p in root.iterdir() if p.name.endswith(".txt"))


def map_text(name: str) -> str:
    """ASCII text of the shipped map ``name`` (e.g. ``"room_3"``, ``"modified_env_closed"``)."""
    path = resources.files(__package__) / "maps" / f"{name}.txt"
    if not path.is_file():
        raise ValueError(f"unknown map {name!r}; shipped maps: {', '.join(map_names())}")
    return path.read_text(encoding="utf-8")


def load_world(name: str) -> GridWorld:
    """The shipped map ``name`` as a :class:`~haql_core.gridworld.GridWorld`."""
    return GridWorld.from_ascii(map_text(name), name=f"{name}.txt")

"""Occupancy maps in the ROS map_server format (a ``.yaml`` next to a ``.pgm``/``.png`` image).

One loader for every package: the simulator builds its walls from it, localization precomputes its
range tables from it, and the analysis draws on it. The format is the one of ``nav2_map_server``:

    image: arena.pgm          # relative to the yaml file
    resolution: 0.05          # metres per pixel
    origin: [0.0, 0.0, 0.0]   # pose of the lower-left pixel (x, y, yaw); yaw must be 0 here
    negate: 0
    occupied_thresh: 0.65
    free_thresh: 0.196
    mode: trinary             # optional; only trinary/scale semantics for occupied/free are used

Pixel occupancy probability is ``p = (255 - v) / 255`` (or ``v / 255`` with ``negate: 1``); a pixel is
occupied when ``p > occupied_thresh``, free when ``p < free_thresh`` and unknown otherwise. Unknown cells
are treated as obstacles by the simulator and as not free by localization.

Array convention: ``occupied[i, j]`` with row ``i = 0`` at the *lowest* y (the image is flipped on load), so
``x = origin_x + (j + 0.5) * resolution`` and ``y = origin_y + (i + 0.5) * resolution`` are cell centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["MapFormatError", "OccupancyMap", "load_map"]


class MapFormatError(ValueError):
    """A map file (yaml or image) is missing or malformed; the message names the file and the problem."""


@dataclass(frozen=True)
class OccupancyMap:
    """A 2-D occupancy grid in world coordinates (metres), map_server conventions.

    Attributes:
        occupied: bool array (rows, cols); True for obstacles (occupied or unknown). Row 0 is the lowest y.
        unknown: bool array (rows, cols); True where the image is neither free nor occupied.
        resolution: cell size in metres.
        origin: (x, y) of the lower-left corner of cell (0, 0), metres.
        source: path of the yaml file the map was read from (empty for maps built in code).
    """

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    source: str = ""

    @property
    def rows(self) -> int:
        """Number of cells along y."""
        return int(self.occupied.shape[0])

    @property
    def cols(self) -> int:
        """Number of cells along x."""
        return int(self.occupied.shape[1])

    @property
    def width(self) -> float:
        """Extent along x in metres."""
        return self.cols * self.resolution

    @property
    def height(self) -> float:
        """Extent along y in metres."""
        return self.rows * self.resolution

    @property
    def free(self) -> np.ndarray:
        """Bool array (rows, cols): cells known to be free."""
        return ~self.occupied

    def world_to_cell(self, x, y):
        """Return integer cell indices ``(i, j)`` (row, col) for world coordinates; may be out of range."""
        j = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64)
        return i, j

    def cell_to_world(self, i, j):
        """Return the world coordinates ``(x, y)`` of the centre of cell ``(i, j)``."""
        x = self.origin[0] + (np.asarray(j) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(i) + 0.5) * self.resolution
        return x, y

    def contains(self, x, y):
        """True where ``(x, y)`` lies inside the map bounds."""
        i, j = self.world_to_cell(x, y)
        return (i >= 0) & (i < self.rows) & (j >= 0) & (j < self.cols)

    def is_free(self, x, y):
        """True where ``(x, y)`` is inside the map and on a free cell (vectorised)."""
        i, j = self.world_to_cell(x, y)
        inside = (i >= 0) & (i < self.rows) & (j >= 0) & (j < self.cols)
        out = np.zeros(np.shape(inside), dtype=bool)
        ii, jj = np.clip(i, 0, self.rows - 1), np.clip(j, 0, self.cols - 1)
        out[...] = inside & ~self.occupied[ii, jj]
        return out

    def occupancy_values(self) -> np.ndarray:
        """int8 array (rows, cols) as in nav_msgs/OccupancyGrid.data: 100 occupied, 0 free, -1 unknown."""
        data = np.where(self.occupied, 100, 0).astype(np.int8)
        data[self.unknown] = -1
        return data

    def save(self, yaml_path: str | Path, *, occupied_thresh: float = 0.65, free_thresh: float = 0.196) -> None:
        """Write the map as ``<name>.yaml`` + ``<name>.pgm`` (trinary: 0 occupied, 254 free, 205 unknown)."""
        from PIL import Image

        yaml_path = Path(yaml_path)
        img = np.full(self.occupied.shape, 254, dtype=np.uint8)
        img[self.occupied] = 0
        img[self.unknown] = 205
        pgm = yaml_path.with_suffix(".pgm")
        Image.fromarray(img[::-1]).save(pgm)
        yaml_path.write_text(
            f"image: {pgm.name}\nmode: trinary\nresolution: {self.resolution}\n"
            f"origin: [{self.origin[0]}, {self.origin[1]}, 0.0]\nnegate: 0\n"
            f"occupied_thresh: {occupied_thresh}\nfree_thresh: {free_thresh}\n"
        )


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a map_server map (yaml + image).

    Raises:
        MapFormatError: the yaml or the image is missing, unreadable, or has invalid fields.
    """
    import yaml
    from PIL import Image, UnidentifiedImageError

    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise MapFormatError(f"{yaml_path}: map yaml file not found")
    try:
        meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MapFormatError(f"{yaml_path}: not valid YAML ({exc.__class__.__name__})") from None
    except OSError as exc:
        raise MapFormatError(f"{yaml_path}: cannot read ({exc.strerror})") from None
    if not isinstance(meta, dict):
        raise MapFormatError(f"{yaml_path}: expected a mapping with image, resolution, origin, ...")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise MapFormatError(f"{yaml_path}: missing field(s) {', '.join(missing)}")
    if meta.get("mode", "trinary") not in ("trinary", "scale", "raw"):
        raise MapFormatError(f"{yaml_path}: mode must be trinary, scale or raw (map_server), got {meta['mode']!r}")
    try:
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = int(meta.get("negate", 0))
        occ_t = float(meta.get("occupied_thresh", 0.65))
        free_t = float(meta.get("free_thresh", 0.196))
    except (TypeError, ValueError):
        raise MapFormatError(f"{yaml_path}: resolution/origin/negate/thresholds must be numbers") from None
    if not (resolution > 0 and math.isfinite(resolution)):
        raise MapFormatError(f"{yaml_path}: resolution must be a positive number, got {meta['resolution']}")
    if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
        raise MapFormatError(f"{yaml_path}: origin must be [x, y, yaw]")
    if abs(origin[2]) > 1e-9:
        raise MapFormatError(f"{yaml_path}: rotated map origins (yaw != 0) are not supported")
    if not (0.0 <= free_t < occ_t <= 1.0):
        raise MapFormatError(f"{yaml_path}: need 0 <= free_thresh < occupied_thresh <= 1")
    image_path = (yaml_path.parent / str(meta["image"])).resolve()
    try:
        with Image.open(image_path) as im:
            pixels = np.asarray(im.convert("L"), dtype=np.float64)
    except FileNotFoundError:
        raise MapFormatError(f"{yaml_path}: image file {meta['image']} not found") from None
    except (UnidentifiedImageError, OSError):
        raise MapFormatError(f"{yaml_path}: image file {meta['image']} is not a readable image") from None
    if pixels.size == 0:
        raise MapFormatError(f"{yaml_path}: image {meta['image']} is empty")
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    occupied = p > occ_t
    free = p < free_t
    unknown = ~occupied & ~free
    return OccupancyMap(
        occupied=(occupied | unknown)[::-1].copy(),
        unknown=unknown[::-1].copy(),
        resolution=resolution,
        origin=(origin[0], origin[1]),
        source=str(yaml_path),
    )

"""The pybullet world: walls built from an occupancy map, the Pioneer 2DX body, contact and sonar queries.

One :class:`World` owns one pybullet client in DIRECT mode (no GUI, no shared state between simulators).
Walls are the map's occupied (and unknown) cells merged into axis-aligned boxes, plus a frame just outside
the map bounds so that the robot can never leave the map. ``World.boxes`` lists the same boxes for
the numba kernels. Sonar rays can be cast with one ``rayTestBatch`` call (they ignore the robot itself through
collision-filter groups); contacts are ``getClosestPoints`` queries on the URDF.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np
from haql_core.occupancy_map import OccupancyMap
from haql_core.robot import yaw_to_quaternion
from scipy import ndimage

from . import kernels, robot


@contextlib.contextmanager
def _quiet_c_output():
    """Silence stdout/stderr at the file-descriptor level (pybullet's C code prints banners and parser errors)."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = (os.dup(1), os.dup(2))
    except (OSError, ValueError):  # no real file descriptors: nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


with _quiet_c_output():
    import pybullet as pb

__all__ = ["WALL_HEIGHT", "World", "WorldError", "map_to_boxes"]

WALL_HEIGHT = 0.5
"""Height of the wall boxes (m); taller than the robot and the sonar ring."""

_WALL_GROUP, _ROBOT_GROUP, _FLOOR_GROUP = 1, 2, 4
_MAX_BOXES_PER_BODY = 256


class WorldError(RuntimeError):
    """The world could not be built (URDF failed to load, empty map, pybullet error)."""


def map_to_boxes(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Merge occupied cells into boxes ``(i0, j0, i1, j1)`` (half-open cell ranges), exactly covering them.

    Runs of occupied cells in each row are merged with identical runs in the following rows.
    """
    boxes: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (j0, j1) -> first row
    rows = occupied.shape[0]
    for i in range(rows + 1):
        runs: set[tuple[int, int]] = set()
        if i < rows:
            row = np.concatenate(([False], occupied[i], [False])).astype(np.int8)
            d = np.diff(row)
            starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
            runs = set(zip(starts.tolist(), ends.tolist()))
        for run in list(open_runs):
            if run not in runs:
                boxes.append((open_runs.pop(run), run[0], i, run[1]))
        for run in runs:
            open_runs.setdefault(run, i)
    return boxes


class World:
    """pybullet scene with the walls of ``occ_map`` and one Pioneer 2DX.

    Args:
        occ_map: the arena.
        dynamic: build a floor and enable gravity (the dynamic backend); otherwise no physics is stepped.
    """

    def __init__(self, occ_map: OccupancyMap, *, dynamic: bool = False, urdf: str | None = None):
        self.map = occ_map
        self.client = pb.connect(pb.DIRECT)
        if self.client < 0:
            raise WorldError("could not start a pybullet DIRECT client")
        try:
            self._build(dynamic, urdf or str(robot.urdf_path()))
        except pb.error as exc:
            self.close()
            raise WorldError(f"pybullet: {exc}") from None
        except WorldError:
            self.close()
            raise
        # Conservative clearance (m) from each cell centre to the nearest obstacle, for fast free-space tests.
        free = ~occ_map.occupied
        edt = ndimage.distance_transform_edt(np.pad(free, 1, constant_values=False))[1:-1, 1:-1]
        self.clearance = edt * occ_map.resolution - occ_map.resolution * math.sqrt(2.0)
        self._clearance_list = self.clearance.tolist()  # python floats: fastest scalar look-ups
        self._ox, self._oy = occ_map.origin
        self._res, self._rows, self._cols = occ_map.resolution, occ_map.rows, occ_map.cols

    # ----------------------------------------------------------------------------------------- build
    def _build(self, dynamic: bool, urdf: str) -> None:
        cid = self.client
        m = self.map
        res = m.resolution
        ox, oy = m.origin
        half_extents, positions = [], []
        for i0, j0, i1, j1 in map_to_boxes(m.occupied):
            half_extents.append([(j1 - j0) * res / 2, (i1 - i0) * res / 2, WALL_HEIGHT / 2])
            positions.append([ox + (j0 + j1) * res / 2, oy + (i0 + i1) * res / 2, WALL_HEIGHT / 2])
        # frame outside the map bounds (1 m thick)
        w, h, t = m.width, m.height, 1.0
        for cx, cy, hx, hy in (
            (ox + w / 2, oy - t / 2, w / 2 + t, t / 2),
            (ox + w / 2, oy + h + t / 2, w / 2 + t, t / 2),
            (ox - t / 2, oy + h / 2, t / 2, h / 2),
            (ox + w + t / 2, oy + h / 2, t / 2, h / 2),
        ):
            half_extents.append([hx, hy, WALL_HEIGHT / 2])
            positions.append([cx, cy, WALL_HEIGHT / 2])
        he, ps = np.asarray(half_extents), np.asarray(positions)
        self.boxes = np.ascontiguousarray(np.column_stack([ps[:, :2] - he[:, :2], ps[:, :2] + he[:, :2]]))
        """float64[m, 4]: every wall box ``(x_min, y_min, x_max, y_max)``, including the frame around the map."""
        self.wall_ids: list[int] = []
        for k in range(0, len(positions), _MAX_BOXES_PER_BODY):
            he, ps = half_extents[k : k + _MAX_BOXES_PER_BODY], positions[k : k + _MAX_BOXES_PER_BODY]
            shape = pb.createCollisionShapeArray(
                [pb.GEOM_BOX] * len(he), halfExtents=he, collisionFramePositions=ps, physicsClientId=cid
            )
            body = pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape, physicsClientId=cid)
            pb.setCollisionFilterGroupMask(body, -1, _WALL_GROUP, _WALL_GROUP | _ROBOT_GROUP, physicsClientId=cid)
            self.wall_ids.append(body)
        if dynamic:
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
            self.floor_id = pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=plane, physicsClientId=cid)
            pb.setCollisionFilterGroupMask(self.floor_id, -1, _FLOOR_GROUP, _ROBOT_GROUP, physicsClientId=cid)
            pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        else:
            self.floor_id = -1
        if not os.path.isfile(urdf):
            raise WorldError(f"{urdf}: URDF file not found")
        try:
            with _quiet_c_output():
                self.robot_id = pb.loadURDF(urdf, [ox + 1.0, oy + 1.0, 0.0], physicsClientId=cid)
        except pb.error:
            raise WorldError(f"{urdf}: URDF failed to load") from None
        # pybullet places a base by its centre of mass; keep the offset to address the URDF base_link frame
        self._com = pb.getDynamicsInfo(self.robot_id, -1, physicsClientId=cid)[3]
        for link in range(-1, pb.getNumJoints(self.robot_id, physicsClientId=cid)):
            pb.setCollisionFilterGroupMask(
                self.robot_id, link, _ROBOT_GROUP, _WALL_GROUP | _FLOOR_GROUP, physicsClientId=cid
            )

    # --------------------------------------------------------------------------------------- queries
    def clearance_at(self, x: float, y: float) -> float:
        """Lower bound of the distance (m) from ``(x, y)`` to the nearest obstacle; negative near/inside walls."""
        j = math.floor((x - self._ox) / self._res)
        i = math.floor((y - self._oy) / self._res)
        if not (0 <= i < self._rows and 0 <= j < self._cols):
            return -1.0
        return self._clearance_list[i][j]

    def stop_radius(self, rule: str, x: float, y: float) -> float:
        """:func:`kernels.translation_stop_radius` of the ``SimConfig.translation_stop`` ``rule`` at ``(x, y)``."""
        return kernels.translation_stop_radius(
            x, y, robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2, rule == "turnable", self.boxes
        )

    def place(self, x: float, y: float, theta: float, z: float = 0.0) -> None:
        """Move the robot's base_link frame to a planar pose (no physics)."""
        c, s = math.cos(theta), math.sin(theta)
        lx, ly, lz = self._com
        pb.resetBasePositionAndOrientation(
            self.robot_id,
            [x + c * lx - s * ly, y + s * lx + c * ly, z + lz],
            list(yaw_to_quaternion(theta)),
            physicsClientId=self.client,
        )

    def base_pose(self) -> tuple[float, float, float]:
        """Return the planar pose ``(x, y, yaw)`` of the robot's base_link frame (from the physics state)."""
        pos, orn = pb.getBasePositionAndOrientation(self.robot_id, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        # full 3-D transform of the COM offset (the body may pitch slightly under physics)
        rot = pb.getMatrixFromQuaternion(orn)
        lx, ly, lz = self._com
        x = pos[0] - (rot[0] * lx + rot[1] * ly + rot[2] * lz)
        y = pos[1] - (rot[3] * lx + rot[4] * ly + rot[5] * lz)
        return x, y, (yaw + 2.0 * math.pi if yaw <= -math.pi else yaw)  # (-pi, pi]

    def collides(self, x: float, y: float, theta: float) -> bool:
        """True if the robot at this pose touches or penetrates a wall (exact pybullet query)."""
        if self.clearance_at(x, y) > robot.CIRCUMSCRIBED_RADIUS + 0.01:
            return False
        self.place(x, y, theta)
        return self.in_contact()

    def in_contact(self) -> bool:
        """True if the robot at its current placement touches a wall."""
        cid = self.client
        for wall in self.wall_ids:
            if pb.getClosestPoints(self.robot_id, wall, 0.0, physicsClientId=cid):
                return True
        return False

    def cast_rays(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Return the hit fraction of each ray (1.0 where nothing is hit); rays ignore the robot."""
        hits = pb.rayTestBatch(
            starts.tolist(), ends.tolist(), numThreads=1, collisionFilterMask=_WALL_GROUP, physicsClientId=self.client
        )
        return np.fromiter((h[2] if h[0] >= 0 else 1.0 for h in hits), dtype=np.float64, count=len(hits))

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if self.client >= 0:
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
            self.client = -1

"""haql_sim: a pybullet Pioneer 2DX simulator for Bianchi et al. (2008), Sec. 6.3 (ROS-free core + a thin node).

Core API (no rclpy): :class:`Simulator`, :class:`SimConfig`, :class:`MacroAction`, :class:`Pose2D` (both from
:mod:`haql_core.robot`), :class:`ActionResult`, :class:`SimError`; the default arena: :func:`default_map_path`.
"""

from haql_core.robot import MacroAction, Pose2D

from .arena import default_map_path
from .core import ActionResult, SimConfig, SimError, Simulator

__all__ = ["ActionResult", "MacroAction", "Pose2D", "SimConfig", "SimError", "Simulator", "default_map_path"]

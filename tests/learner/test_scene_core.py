"""The scene core (markers as numpy, no ROS), the planar TF helpers and the progress bar's quiet mode."""

import io
import math

import numpy as np

from haql_learner.cli.progress import RunProgress
from haql_core.robot import MacroAction
from haql_learner.core.scene import NO_GREEDY, cell_arrows, greedy_actions, greedy_directions, sonar_cone, wall_cells
from haql_learner.core.state import StateSpace, StateSpaceConfig


def test_cell_arrows_one_per_defined_cell_centred_along_the_direction():
    d = np.full((2, 3), np.nan)
    d[0, 1], d[1, 2] = 0.0, math.pi / 2
    a = cell_arrows(d, 0.5, (1.0, 2.0), length=0.8)
    assert a.cells.tolist() == [1, 5]
    np.testing.assert_allclose((a.start + a.end) / 2, [[1.75, 2.25], [2.25, 2.75]])
    np.testing.assert_allclose(a.end - a.start, [[0.4, 0.0], [0.0, 0.4]], atol=1e-12)


def test_greedy_policy_actions_and_directions():
    space = StateSpace(StateSpaceConfig(cells_x=2, cells_y=1, heading_sectors=4))
    q = np.zeros((space.n_states, 4))
    # cell 0: sector 1 (heading pi/2) drives AHEAD with the best value, sector 2 drives BACK with a worse one
    q[0 * 4 + 1] = [-1.0, -5.0, -5.0, -5.0]
    q[0 * 4 + 2] = [-9.0, -3.0, -9.0, -9.0]
    # cell 1: only turns are greedy
    q[1 * 4 + 0] = [-5.0, -5.0, -1.0, -5.0]
    act = greedy_actions(q)
    assert act[1] == MacroAction.AHEAD and act[2] == MacroAction.BACK and act[4] == MacroAction.TURN_LEFT
    assert act[0] == NO_GREEDY and act[5] == NO_GREEDY  # never updated
    d = greedy_directions(q, space)
    assert d.shape == (1, 2)
    assert math.isclose(d[0, 0], space.sector_centre(1)) and math.isnan(d[0, 1])
    q[0 * 4 + 2] = [-9.0, -0.5, -9.0, -9.0]  # now BACK from sector 2 (heading pi) is best: drives towards 0 rad
    back = greedy_directions(q, space)[0, 0] - (space.sector_centre(2) + math.pi)
    assert abs(math.remainder(back, 2 * math.pi)) < 1e-12


def test_walls_and_cones():
    occ = np.zeros((3, 4), bool)
    occ[0, 0] = occ[2, 3] = True
    np.testing.assert_allclose(wall_cells(occ, 0.1, (0.0, 1.0)), [[0.05, 1.05], [0.35, 1.25]])
    tri = sonar_cone(0.1, 0.0, 0.0, 2.0, math.radians(20), segments=4)
    assert tri.shape == (4, 3, 2)
    np.testing.assert_allclose(tri[:, 0], [[0.1, 0.0]] * 4)
    np.testing.assert_allclose(np.hypot(tri[:, 1:, 0] - 0.1, tri[:, 1:, 1]), 2.0)


def test_planar_tf_helpers():
    import pytest

    tf = pytest.importorskip("haql_ros.tf")
    est, odom = (1.0, 2.0, 0.7), (0.3, -0.4, -1.2)
    m2o = tf.map_to_odom(est, odom)
    back = tf.compose(m2o, odom)
    np.testing.assert_allclose(back[:2], est[:2], atol=1e-12)
    assert abs(math.remainder(back[2] - est[2], 2 * math.pi)) < 1e-12
    np.testing.assert_allclose(tf.compose(odom, tf.invert(odom)), [0, 0, 0], atol=1e-12)


def test_progress_is_quiet_off_a_terminal_and_draws_on_one():
    quiet = io.StringIO()
    p = RunProgress(2, 3, stream=quiet)
    p.start_session("haql 0")
    p.update((2, 17, 1, 40))
    p.close()
    assert quiet.getvalue() == ""

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    p = RunProgress(2, 3, stream=tty)
    p.start_session("haql 0")
    p.update((2, 17, 1, 40))
    text = tty.getvalue()
    p.close()
    assert "1/6 episodes" in text and "episode 2: 17 steps" in text and "actions/s" in text and "haql 0" in text

"""Message -> core conversions of the mcl node (haql_localization.conversions)."""

import numpy as np
import pytest

pytest.importorskip("haql_msgs")

from haql_localization import conversions as conv  # noqa: E402
from haql_localization.core import LocalizationError  # noqa: E402

from haql_msgs.msg import SonarArray  # noqa: E402


def _sonar(**kw):
    fields = dict(ranges=[1.0, 2.0], beam_angles=[0.5, -0.5], cone_width=0.26, min_range=0.1, max_range=5.0)
    fields.update(kw)
    return SonarArray(**fields)


def test_mounts_come_from_the_message_when_it_carries_them():
    fallback = np.array([[9.0, 9.0], [9.0, 9.0]])
    geo = conv.sonar_geometry_from_msg(_sonar(mount_x=[0.1, 0.2], mount_y=[0.3, -0.3]), fallback)
    assert np.allclose(geo.mounts, [[0.1, 0.3, 0.5], [0.2, -0.3, -0.5]])
    assert geo.cone_width == pytest.approx(0.26) and geo.max_range == pytest.approx(5.0)


def test_mounts_fall_back_to_the_parameter_without_message_mounts():
    geo = conv.sonar_geometry_from_msg(_sonar(), np.array([[0.1, 0.3], [0.2, -0.3]]))
    assert np.allclose(geo.mounts, [[0.1, 0.3, 0.5], [0.2, -0.3, -0.5]], atol=1e-6)


@pytest.mark.parametrize("kw, fragment", [
    (dict(mount_x=[0.1], mount_y=[0.3]), "1 mount_x"),
    (dict(beam_angles=[0.5]), "beam angles"),
])
def test_inconsistent_arrays_are_rejected(kw, fragment):
    with pytest.raises(LocalizationError, match=fragment):
        conv.sonar_geometry_from_msg(_sonar(**kw), np.zeros((2, 2)))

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


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(mount_x=[0.1], mount_y=[0.3]), "1 mount_x"),
        (dict(beam_angles=[0.5]), "beam angles"),
    ],
)
def test_inconsistent_arrays_are_rejected(kw, fragment):
    with pytest.raises(LocalizationError, match=fragment):
        conv.sonar_geometry_from_msg(_sonar(**kw), np.zeros((2, 2)))


@pytest.mark.parametrize("n, frame", [(0, "map"), (1, "m"), (1237, "map_frame_x")])
def test_particle_cloud_bytes_equal_rclpy_serialization(n, frame):
    import numpy as np
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message, serialize_message

    from haql_localization.conversions import particles_to_cdr, particles_to_msg, stamp_from_ns

    rng = np.random.default_rng(n)
    parts = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), rng.uniform(-np.pi, np.pi, n)])
    stamp = 12_345_678_901
    fast = particles_to_cdr(parts, stamp, frame)
    slow = serialize_message(particles_to_msg(parts, stamp_from_ns(stamp), frame))
    assert len(fast) == len(slow)  # same layout (fast-cdr leaves its padding bytes uninitialised)
    got, ref = deserialize_message(fast, PoseArray), deserialize_message(slow, PoseArray)
    assert got.header == ref.header and got.header.stamp.sec == 12 and got.header.stamp.nanosec == 345_678_901

    def rows(m):
        return np.array(
            [
                [
                    p.position.x,
                    p.position.y,
                    p.position.z,
                    p.orientation.x,
                    p.orientation.y,
                    p.orientation.z,
                    p.orientation.w,
                ]
                for p in m.poses
            ]
        ).reshape(-1, 7)

    np.testing.assert_array_equal(rows(got), rows(ref))
    assert len(got.poses) == n


@pytest.mark.parametrize("res", [0.05, 0.025, 0.1, 0.03])
def test_map_resolution_survives_the_float32_message_field(res):
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import deserialize_message, serialize_message

    msg = OccupancyGrid()
    msg.info.width, msg.info.height, msg.info.resolution = 4, 3, res
    msg.info.origin.orientation.w = 1.0
    msg.data = [0] * 12
    back = deserialize_message(serialize_message(msg), OccupancyGrid)
    assert back.info.resolution != res  # float32 on the wire
    assert conv.map_from_occupancy_grid(back).resolution == res

"""map_server map loading (haql_core.occupancy_map): round trip, conventions and bad input."""

import numpy as np
import pytest

from haql_core.occupancy_map import MapFormatError, OccupancyMap, load_map


def _map():
    occ = np.zeros((20, 30), bool)
    occ[0, :] = True  # bottom row (lowest y)
    occ[5, 3] = True
    unknown = np.zeros_like(occ)
    unknown[10, 10] = True
    return OccupancyMap(occ | unknown, unknown, 0.1, (1.0, 2.0))


def test_save_load_round_trip_keeps_cells_and_geometry(tmp_path):
    m = _map()
    m.save(tmp_path / "m.yaml")
    back = load_map(tmp_path / "m.yaml")
    assert np.array_equal(back.occupied, m.occupied)
    assert np.array_equal(back.unknown, m.unknown)
    assert back.origin == (1.0, 2.0) and back.resolution == pytest.approx(0.1)
    assert back.width == pytest.approx(3.0) and back.height == pytest.approx(2.0)


def test_row_zero_is_lowest_y_and_cell_centres():
    m = _map()
    assert m.world_to_cell(1.35, 2.55) == (5, 3)
    x, y = m.cell_to_world(5, 3)
    assert (x, y) == (pytest.approx(1.35), pytest.approx(2.55))
    free = m.is_free(np.array([1.35, 1.05, 1.55, 9.0]), np.array([2.55, 2.05, 2.55, 2.55]))
    assert free.tolist() == [False, False, True, False]  # wall, bottom row, free, outside


def test_image_is_flipped_so_top_image_row_is_highest_y(tmp_path):
    from PIL import Image

    img = np.full((4, 5), 254, np.uint8)
    img[0, 0] = 0  # top-left pixel of the image = highest y, lowest x
    Image.fromarray(img).save(tmp_path / "t.pgm")
    (tmp_path / "t.yaml").write_text("image: t.pgm\nresolution: 1.0\norigin: [0, 0, 0]\n")
    m = load_map(tmp_path / "t.yaml")
    assert m.occupied[3, 0] and m.occupied.sum() == 1
    assert m.occupancy_values()[3, 0] == 100


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("image: t.pgm\norigin: [0, 0, 0]\n", "missing field(s) resolution"),
        ("image: t.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be a positive"),
        ("image: t.pgm\nresolution: 1\norigin: [0, 0]\n", "origin must be"),
        ("image: nope.pgm\nresolution: 1\norigin: [0, 0, 0]\n", "nope.pgm not found"),
        ("image: t.pgm\nresolution: 1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh < occupied_thresh"),
        ("[unclosed", "not valid YAML"),
    ],
)
def test_malformed_yaml_names_the_problem(tmp_path, text, fragment):
    from PIL import Image

    Image.fromarray(np.full((2, 2), 254, np.uint8)).save(tmp_path / "t.pgm")
    (tmp_path / "t.yaml").write_text(text)
    with pytest.raises(MapFormatError, match="t.yaml") as err:
        load_map(tmp_path / "t.yaml")
    assert fragment in str(err.value)


def test_unreadable_image_is_reported(tmp_path):
    (tmp_path / "t.pgm").write_text("not an image")
    (tmp_path / "t.yaml").write_text("image: t.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match="not a readable image"):
        load_map(tmp_path / "t.yaml")

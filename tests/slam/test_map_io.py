import numpy as np
import pytest
from slam_sim_helpers import loop_world, raycast

from sim2d.slam import OccupancyGrid, load_map, save_map
from workbench.errors import WorkbenchError


def test_map_files_round_trip_in_map_server_format(tmp_path):
    g = OccupancyGrid()
    for p in ([0.5, 0.5, 0.0], [2.0, 0.5, 0.0]):
        for _ in range(3):
            g.update(p, raycast(p, loop_world()))
    pgm, yml = save_map(g, tmp_path / "map")
    text = yml.read_text()
    for key in ("image: map.pgm", "resolution: 0.05", "negate: 0", "occupied_thresh: 0.65",
                "free_thresh: 0.196", "origin: ["):
        assert key in text
    assert pgm.read_bytes().startswith(b"P5")
    h = load_map(yml)
    assert h.shape == g.shape and np.allclose(h.origin_xy, g.origin_xy)
    assert np.array_equal(h.occupied(), g.occupied()) and np.array_equal(h.free(), g.free())
    # Row 0 of the image is the top (north) of the map.
    from PIL import Image
    img = np.asarray(Image.open(pgm))
    assert np.array_equal(img[::-1] == 0, g.occupied())


def test_load_map_errors_name_the_file(tmp_path):
    with pytest.raises(WorkbenchError, match="not found"):
        load_map(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: x.pgm\n")
    with pytest.raises(WorkbenchError, match="bad.yaml: map yaml must have keys"):
        load_map(bad)
    bad.write_text("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(WorkbenchError, match="cannot read map image"):
        load_map(bad)

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench import FACE_CODES, FACES, Box, LayoutAnnotation, WorkbenchError


def test_face_codes_follow_face_order_from_one():
    assert [FACE_CODES[f] for f in FACES] == [1, 2, 3, 4, 5, 6]


def test_box_rejects_zero_width():
    with pytest.raises(WorkbenchError, match="width and height must be > 0"):
        Box(0, 0, 0, 5, "door")


def test_box_rejects_nan():
    with pytest.raises(WorkbenchError, match="finite"):
        Box(np.nan, 0, 1, 1, "door")


def test_box_rejects_empty_label():
    with pytest.raises(WorkbenchError, match="label"):
        Box(0, 0, 1, 1, "")


def test_box_clipped_to_image_keeps_inside_part():
    b = Box(-5, 10, 20, 100, "door").clipped(width=10, height=50)
    assert b.xywh == (0.0, 10.0, 10.0, 40.0)


def test_box_clipped_outside_image_is_none():
    assert Box(100, 100, 5, 5, "sign").clipped(50, 50) is None


@given(st.floats(0, 1e3), st.floats(0, 1e3), st.floats(0.1, 1e3), st.floats(0.1, 1e3),
       st.floats(0.1, 10))
def test_box_scaling_scales_area_quadratically(x, y, w, h, s):
    b = Box(x, y, w, h, "door")
    assert np.isclose(b.scaled(s).area, b.area * s * s)


def test_layout_rejects_unknown_face():
    with pytest.raises(WorkbenchError, match="unknown layout face"):
        LayoutAnnotation(polygons={"roof": [[0, 0], [1, 0], [1, 1]]})


def test_layout_face_map_fills_polygons_with_codes():
    lay = LayoutAnnotation(polygons={
        "floor": [[0, 5], [10, 5], [10, 10], [0, 10]],
        "middle": [[0, 0], [10, 0], [10, 5], [0, 5]],
    })
    fm = lay.face_map(10, 10)
    assert fm[8, 5] == FACE_CODES["floor"]
    assert fm[2, 5] == FACE_CODES["middle"]

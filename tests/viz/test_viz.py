"""Overlays and plots: they draw where they should and are titled like the thesis."""

from __future__ import annotations

import numpy as np
import pytest

from workbench import viz
from workbench.annotation import FACE_CODES, Annotation, Box, LayoutAnnotation
from workbench.datasets import ListDataset
from workbench.errors import WorkbenchError
from workbench.imageio import read_image
from workbench.metrics import evaluate_detections


def test_draw_boxes_draws_the_outline_in_the_class_colour_and_keeps_the_input():
    im = np.zeros((60, 80, 3), np.uint8)
    out = viz.draw_boxes(im, [Box(20, 20, 30, 30, "door")], labels=False, thickness=1)
    assert not im.any()
    assert np.allclose(out[35, 20], viz.CLASS_COLOURS["door"], atol=60)  # left edge
    assert not out[35, 35].any()  # inside stays untouched


def test_draw_boxes_labels_detections_with_confidence():
    im = np.zeros((120, 200, 3), np.uint8)
    with_label = viz.draw_boxes(im, [Box(40, 60, 50, 40, "door", score=0.9)])
    without = viz.draw_boxes(im, [Box(40, 60, 50, 40, "door", score=0.9)], labels=False)
    assert (with_label[40:60] != without[40:60]).any()  # label drawn above the box


def test_partial_boxes_are_dashed():
    im = np.zeros((100, 100, 3), np.uint8)
    out = viz.draw_boxes(im, [Box(10, 10, 80, 80, "door", partial=True)], labels=False,
                         thickness=1)
    edge = out[10, 10:90].any(axis=1)
    assert 0.3 < edge.mean() < 0.8


def test_face_map_colours_are_fixed():
    m = np.array([[FACE_CODES["floor"], FACE_CODES["ceiling"], 0]], np.uint8)
    rgb = viz.face_map_rgb(m)
    assert tuple(rgb[0, 0]) == viz.FACE_COLOURS["floor"]
    assert tuple(rgb[0, 1]) == viz.FACE_COLOURS["ceiling"] and not rgb[0, 2].any()


def test_overlay_face_map_leaves_unlabelled_pixels():
    im = np.full((2, 2, 3), 100, np.uint8)
    m = np.array([[1, 0], [0, 0]], np.uint8)
    out = viz.overlay_face_map(im, m)
    assert (out[1, 1] == 100).all() and (out[0, 0] != 100).any()


def test_overlay_face_map_size_mismatch():
    with pytest.raises(WorkbenchError, match="differ in size"):
        viz.overlay_face_map(np.zeros((2, 2, 3), np.uint8), np.zeros((3, 3), np.uint8))


def test_draw_layout_fills_faces():
    lay = LayoutAnnotation(polygons={"floor": [[0, 50], [99, 50], [99, 99], [0, 99]]},
                           corners=[[50, 50]])
    out = viz.draw_layout(np.zeros((100, 100, 3), np.uint8), lay)
    assert out[80, 20, 2] > out[80, 20, 0]  # blue-ish floor
    assert not out[20, 20].any()


def test_vanishing_lines_coloured_by_membership():
    seg = np.array([[0, 10, 99, 10], [10, 0, 10, 99], [50, 0, 50, 99]], float)
    out = viz.draw_vanishing_lines(np.zeros((100, 100, 3), np.uint8), seg, np.array([0, 1, -1]),
                                   thickness=1)
    assert np.allclose(out[10, 70], viz.VP_COLOURS[0], atol=60)
    assert np.allclose(out[70, 10], viz.VP_COLOURS[1], atol=60)
    assert np.allclose(out[70, 50], 160, atol=60) and np.ptp(out[70, 50].astype(int)) < 5
    with pytest.raises(WorkbenchError, match="membership has 2 entries for 3"):
        viz.draw_vanishing_lines(np.zeros((5, 5, 3), np.uint8), seg, np.array([0, 1]))


def _eval():
    gt = [[Box(0, 0, 10, 10, "door")], [Box(0, 0, 10, 10, "door")]]
    dt = [[Box(0, 0, 10, 10, "door", score=0.9)], [Box(50, 50, 5, 5, "door", score=0.8)]]
    return evaluate_detections(dt, gt)["door"]


def test_precision_recall_plot_is_titled_like_the_thesis(tmp_path):
    fig = viz.plot_precision_recall(_eval(), path=tmp_path / "pr.png")
    assert fig.axes[0].get_title() == "Average Precision = 0.50"
    assert read_image(tmp_path / "pr.png").shape[2] == 3


def test_miss_rate_plot_is_log_log_and_titled(tmp_path):
    e = _eval()
    fig = viz.plot_miss_rate(e, path=tmp_path / "mr.png")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.get_title() == f"Log Average Miss Rate = {e.lamr_matlab:.2f}"
    assert (tmp_path / "mr.png").is_file()


def test_plot_rejects_unknown_ap_variant():
    with pytest.raises(WorkbenchError, match="`ap` must be"):
        viz.plot_precision_recall(_eval(), ap="pascal")


def test_face_map_plot_has_a_legend_of_present_faces():
    fig = viz.plot_face_map(np.array([[1, 3], [3, 3]], np.uint8))
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts == ["floor", "middle"]


def test_contact_sheet_tiles_samples():
    anns = [Annotation(f"{i}.png", 40, 30, boxes=[Box(5, 5, 10, 10, "door")]) for i in range(5)]
    ds = ListDataset(anns, [np.full((30, 40, 3), 50, np.uint8)] * 5)
    sheet = viz.contact_sheet(ds, columns=2, tile=(80, 60))
    assert sheet.shape == (3 * (60 + 16), 160, 3)
    with pytest.raises(WorkbenchError, match="empty"):
        viz.contact_sheet(ListDataset([], []))


def test_vanishing_directions_draw_the_horizon_through_a_level_camera_centre():
    vp = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    out = viz.draw_vanishing_directions(np.zeros((80, 100, 3), np.uint8), vp, 100.0,
                                        thickness=1)
    row = out[40]
    white = (row.min(axis=1) > 150).mean()
    assert 0.3 < white < 0.9  # dashed white horizon at the principal-point row
    assert (out[75, 50] > 0).any()  # the vertical (y down) ray runs down the centre column
    with pytest.raises(WorkbenchError, match="`focal` must be > 0"):
        viz.draw_vanishing_directions(out, vp, 0.0)

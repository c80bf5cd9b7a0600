"""Sources (folder, video, data set), import of COCO/YOLO/Hedau labels, training export."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from labelling.session import LabelSession
from labelling.sources import (
    ArraySource,
    DatasetSource,
    FolderSource,
    VideoSource,
    open_source,
)
from workbench.acf.evaluate import annotation_truth
from workbench.annotation import Annotation, Box
from workbench.datasets import ListDataset, load, load_coco, write_coco, write_yolo
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


def _data_root() -> Path:
    env = os.environ.get("SCENE_WORKBENCH_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data"


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(3):
        write_image(d / f"im{i}.png", np.full((30, 40, 3), 50 * i, np.uint8))
    (d / "notes.txt").write_text("not an image")
    (d / "broken.jpg").write_bytes(b"\xff\xd8 this is not really a jpeg")
    return d


def test_folder_skips_and_lists_non_images_and_unreadable_files(folder):
    src = FolderSource(folder)
    assert src.names == ["im0.png", "im1.png", "im2.png"]
    skipped = dict(src.skipped)
    assert set(skipped) == {"notes.txt", "broken.jpg"}
    assert "not an image" in skipped["notes.txt"] and "unreadable" in skipped["broken.jpg"]
    assert src.size(1) == (40, 30) and src.image(1)[0, 0, 0] == 50


def test_skipped_files_are_recorded_in_the_session_file(folder, tmp_path):
    with LabelSession(tmp_path / "s.json", folder) as s:
        assert len(s) == 3
    from workbench.fileio import read_json
    skipped = read_json(tmp_path / "s.json")["workbench_session"]["skipped"]
    assert sorted(n for n, _ in skipped) == ["broken.jpg", "notes.txt"]


def test_folder_without_images_is_refused(tmp_path):
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(WorkbenchError, match="no readable images"):
        FolderSource(tmp_path)


def test_missing_folder_is_refused(tmp_path):
    with pytest.raises(WorkbenchError, match="not an image folder"):
        open_source(tmp_path / "missing")


def test_video_frames_are_read_in_order(tmp_path):
    p = tmp_path / "walk.avi"
    vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    if not vw.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG AVI files")
    for i in range(6):
        vw.write(np.full((48, 64, 3), 40 * i, np.uint8))
    vw.release()
    src = open_source(p)
    assert isinstance(src, VideoSource) and len(src) == 6
    assert src.names[2] == "walk_000002.png"
    assert abs(int(src.image(3).mean()) - 120) <= 3
    assert len(VideoSource(p, step=2)) == 3 and len(VideoSource(p, max_frames=2)) == 2


def test_not_a_video_is_refused(tmp_path):
    p = tmp_path / "fake.mp4"
    p.write_bytes(b"nothing")
    with pytest.raises(WorkbenchError, match="video"):
        VideoSource(p)


def test_dataset_source_and_spec(tmp_path):
    ds = load("synth:rooms?n=2&seed=0&width=64&height=48")
    src = open_source(ds)
    assert isinstance(src, DatasetSource) and len(src) == 2
    assert src.size(0) == (64, 48) and src.image(0).shape == (48, 64, 3)
    assert isinstance(open_source("synth:rooms?n=2&width=64&height=48"), DatasetSource)


def test_array_source_refuses_duplicate_names():
    with pytest.raises(WorkbenchError, match="unique"):
        ArraySource([np.zeros((4, 4, 3), np.uint8)] * 2, names=["a", "a"])


def test_import_coco_from_another_tool_keeps_its_fields(folder, tmp_path):
    other = tmp_path / "other.json"
    write_coco([Annotation("im1.png", 40, 30,
                           boxes=[Box(1, 2, 10, 12, "door", extra={"tool": "cvat"})],
                           tags=["corridor"])], other)
    with LabelSession(tmp_path / "s.json", folder) as s:
        assert s.import_labels(other) == 1
        (b,) = s.boxes(1)
        assert b.xywh == (1, 2, 10, 12) and b.extra["tool"] == "cvat"
        assert s.annotation(1).tags == ["corridor"]
        s.undo()  # one undo step
        assert s.boxes(1) == []


def test_import_yolo_labels_adds_their_classes(folder, tmp_path):
    anns = [Annotation(f"im{i}.png", 40, 30, boxes=[Box(4, 4, 8, 10, "handle")])
            for i in range(3)]
    imgs = [np.zeros((30, 40, 3), np.uint8)] * 3
    yolo_dir = tmp_path / "yolo"
    write_yolo(ListDataset(anns, imgs), yolo_dir, progress=False, image_format="png")
    with LabelSession(tmp_path / "s.json", folder) as s:
        assert s.import_labels(f"yolo:{yolo_dir}") == 3
        assert "handle" in s.classes
        assert abs(s.boxes(2)[0].x - 4) < 0.01 and abs(s.boxes(2)[0].h - 10) < 0.01


def test_import_hedau_layouts_from_the_real_data():
    root = _data_root() / "hedau"
    if not root.is_dir():
        pytest.skip(f"real Hedau data not found at {root} (set SCENE_WORKBENCH_DATA)")
    ds = load(f"hedau:{root}?limit=2")
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        with LabelSession(Path(d) / "s.json", ds) as s:
            assert s.import_labels(ds) == 2
            lay = s.annotation(0).layout
            assert lay is not None and len(lay.polygons) >= 2


def test_export_is_read_back_by_the_coco_loader_with_images(tmp_path, folder):
    with LabelSession(tmp_path / "s.json", folder) as s:
        s.add_box(0, 1, 2, 10, 12, "door")
        s.add_box(0, 20, 5, 8, 8, "sign", partial=True)
        s.set_flag(2, "done")  # a reviewed negative
        s.set_propagated({1: [Box(3, 3, 5, 5, "door")]})  # not accepted: not exported
        out = s.export(tmp_path / "export")
    ds = load_coco(out)
    assert [a.file_name for a in ds.annotations()] == ["im0.png", "im2.png"]
    assert [b.xywh for b in ds.annotation(0).boxes] == [(1, 2, 10, 12), (20, 5, 8, 8)]
    assert ds.annotation(0).boxes[1].partial and ds.annotation(1).boxes == []
    assert ds.categories == ["door", "text", "sign"]
    assert ds[0].image.shape == (30, 40, 3)  # images were copied beside the JSON
    assert len(load(f"coco:{out}")) == 2


def test_export_says_which_classes_each_frame_is_boxed_for(tmp_path, folder):
    with LabelSession(tmp_path / "s.json", folder) as s:
        s.add_box(0, 1, 2, 10, 12, "door")
        s.set_polygon(1, "floor", [[0, 20], [40, 20], [40, 30], [0, 30]])  # surfaces only
        s.set_flag(2, "done")
        s.add_class("handle")
        out = s.export(tmp_path / "export")
    ds = load_coco(out)
    every = ["door", "text", "sign", "handle"]
    assert [a.labelled for a in ds.annotations()] == [every, [], every]
    # the surfaces-only frame has unboxed doors: not a door negative, an ignore region
    truth = annotation_truth(ds.annotation(1), ["door"])
    assert [(b.ignore, b.extra.get("unlabelled")) for b in truth] == [(True, True)]
    assert annotation_truth(ds.annotation(2), ["door"]) == []


def test_export_with_propagated_and_without_copying(tmp_path, folder):
    with LabelSession(tmp_path / "s.json", folder) as s:
        s.set_propagated({1: [Box(3, 3, 5, 5, "door")]})
        out = s.export(tmp_path / "e", include_propagated=True, only_labelled=False,
                       copy_images=False)
    ds = load_coco(out)
    assert len(ds) == 3 and len(ds.annotation(1).boxes) == 1
    assert ds[1].image.shape == (30, 40, 3)  # absolute paths to the originals
    assert ds.annotation(1).labelled == ["door", "text", "sign"]


def test_a_frame_whose_propagated_boxes_are_left_out_is_no_negative(tmp_path, folder):
    with LabelSession(tmp_path / "s.json", folder) as s:
        s.set_propagated({1: [Box(3, 3, 5, 5, "door")]})
        ds = load_coco(s.export(tmp_path / "e", only_labelled=False))
    assert [a.labelled for a in ds.annotations()] == [["door", "text", "sign"], [],
                                                      ["door", "text", "sign"]]


def test_export_of_in_memory_frames_encodes_them(tmp_path):
    frames = [np.full((20, 30, 3), 90, np.uint8)]
    with LabelSession(tmp_path / "s.json", frames) as s:
        s.add_box(0, 2, 2, 5, 5, "text")
        out = s.export(tmp_path / "e")
    assert load_coco(out)[0].image.shape == (20, 30, 3)


def test_export_with_nothing_labelled_is_refused(tmp_path, folder):
    with LabelSession(tmp_path / "s.json", folder) as s:
        with pytest.raises(WorkbenchError, match="nothing to export"):
            s.export(tmp_path / "e")

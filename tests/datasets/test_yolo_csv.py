"""YOLO and box-CSV readers/writers on small files written here, and on the real data."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.annotation import Annotation, Box
from workbench.datasets import ListDataset
from workbench.datasets.csv_boxes import CSV_COLUMNS, load_csv_boxes, write_csv_boxes
from workbench.datasets.yolo import load_yolo, write_yolo
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


def _yolo_folder(tmp_path, lines="0 0.5 0.5 0.2 0.4\n1 0.25 0.25 0.1 0.1\n",
                 names="door\nhandle\n"):
    write_image(tmp_path / "images" / "a.png", np.zeros((50, 100, 3), np.uint8))
    write_image(tmp_path / "images" / "b.png", np.zeros((50, 100, 3), np.uint8))
    (tmp_path / "labels").mkdir()
    (tmp_path / "labels" / "a.txt").write_text(lines)
    (tmp_path / "obj.names").write_text(names)
    return tmp_path


def test_yolo_boxes_are_denormalised_to_pixels(tmp_path):
    ds = load_yolo(_yolo_folder(tmp_path))
    a = ds.annotation(0)
    assert (a.width, a.height) == (100, 50)
    assert [(b.label, b.xywh) for b in a.boxes] == [("door", (40, 15, 20, 20)),
                                                    ("handle", (20, 10, 10, 5))]
    assert ds.annotation(1).boxes == []  # no label file: no boxes
    assert ds[0].image.shape == (50, 100, 3)


def test_yolo_class_selection_and_renaming(tmp_path):
    _yolo_folder(tmp_path)
    assert load_yolo(tmp_path, classes=["door"]).classes == ["door"]
    assert load_yolo(tmp_path, classes={"handle": "knob"}).classes == ["knob"]


def test_yolo_box_touching_the_border_is_partial(tmp_path):
    ds = load_yolo(_yolo_folder(tmp_path, lines="0 0.05 0.5 0.1 0.2\n"))
    assert ds.annotation(0).boxes[0].partial


def test_yolo_round_trip_through_writer(tmp_path):
    ds = load_yolo(_yolo_folder(tmp_path / "in"))
    write_yolo(ds, tmp_path / "out", classes=["door", "handle"], image_format="png",
               progress=False)
    back = load_yolo(tmp_path / "out")
    assert [b.xywh for b in back.annotation(0).boxes] == pytest.approx(
        [b.xywh for b in ds.annotation(0).boxes])
    assert (tmp_path / "out" / "obj.names").read_text() == "door\nhandle\n"


@pytest.mark.parametrize("line, msg", [("0 0.5 0.5 0.2\n", r"line 1: expected 'class cx cy w h'"),
                                       ("x 0.5 0.5 0.2 0.2\n", "line 1: not numbers"),
                                       ("7 0.5 0.5 0.2 0.2\n", "line 1: class index 7"),
                                       ("0 0.5 0.5 0 0.2\n", "line 1 has zero or negative"),
                                       ("0 3 3 0.1 0.1\n", "outside the 100x50 image")])
def test_malformed_yolo_lines_name_file_and_line(tmp_path, line, msg):
    _yolo_folder(tmp_path, lines="\n" * 0 + line)
    with pytest.raises(WorkbenchError, match=rf"a.txt: .*{msg}"):
        load_yolo(tmp_path)


def test_yolo_bad_boxes_can_be_dropped_with_a_warning(tmp_path):
    from workbench.datasets import BoxCheck

    _yolo_folder(tmp_path, lines="0 0.5 0.5 0 0.2\n0 0.5 0.5 0.2 0.2\n")
    with pytest.warns(UserWarning, match="dropped"):
        ds = load_yolo(tmp_path, check=BoxCheck(strict=False))
    assert len(ds.annotation(0).boxes) == 1


def test_yolo_without_names_file_is_an_error(tmp_path):
    _yolo_folder(tmp_path)
    (tmp_path / "obj.names").unlink()
    with pytest.raises(WorkbenchError, match="no class-name file"):
        load_yolo(tmp_path)


def test_yolo_corrupt_image_is_named(tmp_path):
    _yolo_folder(tmp_path)
    (tmp_path / "images" / "b.png").write_bytes(b"garbage")
    with pytest.raises(WorkbenchError, match="b.png: not a readable image"):
        load_yolo(tmp_path)


def test_real_doordetect_loads(shared_data):
    ds = load_yolo(shared_data("doordetect"), classes=["door"])
    assert len(ds) == 138 and ds.classes == ["door"]
    assert ds.class_counts()["door"] > 100
    assert ds[0].image.ndim == 3


# --- CSV -----------------------------------------------------------------------


def _csv(tmp_path, rows):
    write_image(tmp_path / "images" / "f.jpg", np.zeros((64, 36, 3), np.uint8))
    text = ",".join(CSV_COLUMNS) + "\n" + "".join(r + "\n" for r in rows)
    (tmp_path / "boxes.csv").write_text(text)
    return tmp_path / "boxes.csv"


def test_csv_rows_group_into_images_with_distance(tmp_path):
    p = _csv(tmp_path, ["Exit_sign,5.0,f.jpg,64,36,20,10,30,20",
                        "Exit_sign,,f.jpg,64,36,30,25,10,5"])
    ds = load_csv_boxes(p, classes={"Exit_sign": "sign"})
    a = ds.annotation(0)
    assert len(ds) == 1 and (a.width, a.height) == (36, 64)
    assert [b.xywh for b in a.boxes] == [(10, 20, 10, 10), (25, 5, 5, 5)]
    assert a.boxes[0].extra == {"distance_m": 5.0} and a.boxes[1].extra == {}
    assert ds.classes == ["sign"] and ds[0].image.shape == (64, 36, 3)


def test_csv_round_trip(tmp_path):
    a = Annotation("f.jpg", 36, 64, boxes=[Box(1.5, 2, 3, 4, "sign", extra={"distance_m": 2.5})])
    p = write_csv_boxes([a], tmp_path / "b.csv")
    b = load_csv_boxes(p).annotation(0).boxes[0]
    assert b.xywh == (1.5, 2, 3, 4) and b.extra["distance_m"] == 2.5


def test_csv_missing_column_is_named(tmp_path):
    (tmp_path / "b.csv").write_text("class,filename\nx,y\n")
    with pytest.raises(WorkbenchError, match=r"b.csv: CSV lacks column\(s\) \['height'"):
        load_csv_boxes(tmp_path / "b.csv")


def test_csv_bad_number_names_the_line(tmp_path):
    p = _csv(tmp_path, ["Exit_sign,5.0,f.jpg,64,36,20,10,30,20", "Exit_sign,1,f.jpg,64,36,a,1,2,3"])
    with pytest.raises(WorkbenchError, match="line 3: a number column"):
        load_csv_boxes(p)


def test_csv_box_outside_image_names_the_line(tmp_path):
    p = _csv(tmp_path, ["Exit_sign,5.0,f.jpg,64,36,200,100,30,20"])
    with pytest.raises(WorkbenchError, match="box at line 2 lies outside the 36x64 image"):
        load_csv_boxes(p)


def test_csv_unknown_class_in_option_is_an_error(tmp_path):
    p = _csv(tmp_path, ["Exit_sign,5.0,f.jpg,64,36,20,10,30,20"])
    with pytest.raises(WorkbenchError, match="did you mean 'Exit_sign'"):
        load_csv_boxes(p, classes=["exit_sign"])


def test_csv_missing_file(tmp_path):
    with pytest.raises(WorkbenchError, match="no.csv: CSV file not found"):
        load_csv_boxes(tmp_path / "no.csv")


def test_real_exit_signs_load(shared_data):
    ds = load_csv_boxes(shared_data("exitsigns") / "boxes.csv", classes={"Exit_sign": "sign"})
    assert len(ds) == 122 and ds.classes == ["sign"]
    im = ds[0].image
    assert im.shape[:2] == (ds.annotation(0).height, ds.annotation(0).width)


def test_writing_yolo_rejects_unlisted_class(tmp_path):
    ds = ListDataset([Annotation("a.png", 4, 4, boxes=[Box(0, 0, 2, 2, "cat")])],
                     [np.zeros((4, 4, 3), np.uint8)])
    with pytest.raises(WorkbenchError, match="class 'cat' of a.png is not in classes"):
        write_yolo(ds, tmp_path, classes=["door"], progress=False)

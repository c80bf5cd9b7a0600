"""``workbench datasets show``: counts, contact sheet, errors without tracebacks."""

from __future__ import annotations

import json

import numpy as np

from workbench.annotation import Annotation, Box, LayoutAnnotation
from workbench.datasets import ListDataset, save_dataset
from workbench.imageio import read_image


def _run(argv, capsys):
    from workbench.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def _dataset(tmp_path):
    lm = np.ones((30, 40), np.uint8)
    lm[:10] = 3
    anns = [Annotation("a.png", 40, 30, boxes=[Box(1, 1, 10, 10, "door"),
                                                Box(20, 5, 5, 5, "door", partial=True),
                                                Box(2, 2, 4, 4, "sign")],
                       layout=LayoutAnnotation(polygons={"floor": [[0, 10], [40, 10],
                                                                    [40, 30], [0, 30]]},
                                               label_map=lm)),
            Annotation("b.png", 40, 30)]
    imgs = [np.full((30, 40, 3), 90, np.uint8)] * 2
    return save_dataset(ListDataset(anns, imgs), tmp_path / "ds", image_format="png",
                        progress=False)


def test_show_prints_counts_as_json_and_writes_sheet(tmp_path, capsys):
    p = _dataset(tmp_path)
    rc, out, _ = _run(["datasets", "show", f"coco:{p}", "--out", str(tmp_path / "s.png"),
                       "--json"], capsys)
    d = json.loads(out)
    assert rc == 0 and d["n_images"] == 2 and d["classes"] == {"door": 2, "sign": 1}
    assert d["visibility"]["door"] == {"full": 1, "partial": 1}
    assert d["faces"]["floor"] == 1 and d["faces"]["middle"] == 1
    assert read_image(tmp_path / "s.png").shape[2] == 3


def test_show_prints_a_table(tmp_path, capsys):
    p = _dataset(tmp_path)
    rc, out, _ = _run(["datasets", "show", str(p), "--out", "-"], capsys)
    assert rc == 0 and "door" in out and "partial" in out and "images     2" in out


def test_show_bad_spec_exits_2_without_traceback(tmp_path, capsys):
    rc, _, err = _run(["datasets", "show", "cooc:x.json", "--out", "-"], capsys)
    assert rc == 2 and "did you mean 'coco'" in err and "Traceback" not in err


def test_show_missing_file_exits_2(tmp_path, capsys):
    rc, _, err = _run(["datasets", "show", f"coco:{tmp_path / 'no.json'}", "--out", "-"],
                      capsys)
    assert rc == 2 and "no.json: file not found" in err


def test_convert_yolo_to_coco_keeps_boxes(tmp_path, capsys):
    from workbench.datasets.coco import load_coco
    from workbench.imageio import write_image

    write_image(tmp_path / "y" / "images" / "a.png", np.zeros((20, 40, 3), np.uint8))
    (tmp_path / "y" / "labels").mkdir()
    (tmp_path / "y" / "labels" / "a.txt").write_text("0 0.5 0.5 0.5 0.5\n")
    (tmp_path / "y" / "obj.names").write_text("door\n")
    rc, out, _ = _run(["datasets", "convert", f"yolo:{tmp_path / 'y'}", str(tmp_path / "c"),
                       "--format", "coco", "--image-format", "png", "--no-progress"], capsys)
    assert rc == 0 and "wrote 1 images as coco" in out
    b = load_coco(tmp_path / "c" / "annotations.json").annotation(0).boxes[0]
    assert (b.label, b.xywh) == ("door", (10, 5, 20, 10))


def test_convert_to_csv(tmp_path, capsys):
    p = _dataset(tmp_path)
    rc, _, _ = _run(["datasets", "convert", str(p), str(tmp_path / "b.csv"), "--format", "csv"],
                    capsys)
    assert rc == 0 and (tmp_path / "b.csv").read_text().count("\n") == 4  # header + 3 boxes

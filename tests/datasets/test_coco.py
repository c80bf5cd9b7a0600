"""COCO JSON round trips, the layout extension, detections files and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Annotation, Box, LayoutAnnotation
from workbench.datasets import ListDataset
from workbench.datasets.coco import (
    decode_label_map,
    encode_label_map,
    load_coco,
    load_detections,
    save_dataset,
    write_coco,
    write_detections,
)
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


def _layout(h=30, w=40):
    lm = np.zeros((h, w), np.uint8)
    lm[20:] = 1
    lm[:20, :10] = 2
    lm[:20, 10:] = 3
    lm[5:8, 5:9] = 6
    return LayoutAnnotation(
        polygons={"floor": [[0, 20], [40, 20], [40, 30], [0, 30]],
                  "left": [[0, 0], [10, 0], [10, 20], [0, 20]]},
        corners=[[10, 20], [10, 0]], fields=lm.copy(), label_map=lm, room_type=5,
        vp=np.eye(3), focal=500.0)


def _annotations():
    a = Annotation("a.png", 40, 30, boxes=[Box(1, 2, 10, 20, "door", partial=True,
                                                 visible_fraction=0.5),
                                             Box(3, 3, 4, 4, "sign", ignore=True)],
                   layout=_layout(), tags=["corridor"])
    b = Annotation("b.png", 40, 30, boxes=[Box(0, 0, 5, 5, "door")])
    return [a, b]


def test_label_map_rle_round_trip_on_random_maps():
    rng = np.random.default_rng(0)
    m = rng.integers(0, 7, (17, 23)).astype(np.uint8)
    assert np.array_equal(decode_label_map(encode_label_map(m)), m)


def test_label_map_rle_rejects_wrong_total():
    with pytest.raises(WorkbenchError, match="counts sum"):
        decode_label_map({"size": [2, 2], "values": [1], "counts": [3]})


def test_write_coco_then_load_keeps_boxes_flags_and_layout(tmp_path):
    p = write_coco(_annotations(), tmp_path / "gt.json")
    ds = load_coco(p)
    assert len(ds) == 2 and ds.categories == ["door", "sign"]
    a = ds.annotation(0)
    assert [b.xywh for b in a.boxes] == [(1, 2, 10, 20), (3, 3, 4, 4)]
    assert a.boxes[0].partial and a.boxes[0].visible_fraction == 0.5
    assert a.boxes[1].ignore and not a.boxes[0].ignore
    assert a.tags == ["corridor"]
    lay = a.layout
    assert lay.room_type == 5 and lay.focal == 500.0
    assert np.array_equal(lay.label_map, _layout().label_map)
    assert np.allclose(lay.polygons["floor"], _layout().polygons["floor"])
    assert np.allclose(lay.vp, np.eye(3))
    assert ds.annotation(1).layout is None


def test_write_coco_writes_coco_fields(tmp_path):
    doc = json.loads(write_coco(_annotations(), tmp_path / "gt.json").read_text())
    ann = doc["annotations"][1]
    assert ann["bbox"] == [3, 3, 4, 4] and ann["area"] == 16 and ann["iscrowd"] == 1
    assert {c["name"]: c["id"] for c in doc["categories"]} == {"door": 1, "sign": 2}


def test_unknown_fields_from_other_tools_are_written_back(tmp_path):
    doc = {"info": {"year": 2020}, "licenses": [{"id": 1, "name": "x"}],
           "categories": [{"id": 7, "name": "door"}],
           "images": [{"id": 42, "file_name": "a.jpg", "width": 10, "height": 10,
                       "coco_url": "http://x"}],
           "annotations": [{"id": 9, "image_id": 42, "category_id": 7, "bbox": [1, 1, 2, 2],
                            "segmentation": [[1, 1, 3, 1, 3, 3]]}]}
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc))
    ds = load_coco(src)
    assert ds.annotation(0).extra["coco_url"] == "http://x"
    assert ds.annotation(0).boxes[0].extra["segmentation"] == [[1, 1, 3, 1, 3, 3]]
    out = json.loads(write_coco(ds.annotations(), tmp_path / "out.json",
                                categories=ds.categories, info=ds.info,
                                top_level=ds.top_level).read_text())
    assert out["licenses"] == doc["licenses"] and out["info"] == {"year": 2020}
    assert out["images"][0]["id"] == 42 and out["images"][0]["coco_url"] == "http://x"
    assert out["annotations"][0]["id"] == 9
    assert out["annotations"][0]["segmentation"] == [[1, 1, 3, 1, 3, 3]]


def test_write_coco_keeps_previous_version(tmp_path):
    p = tmp_path / "gt.json"
    write_coco(_annotations()[:1], p)
    write_coco(_annotations(), p)
    assert len(json.loads((tmp_path / "gt.json.bak").read_text())["images"]) == 1


def test_save_dataset_writes_images_and_reads_them_lazily(tmp_path):
    rng = np.random.default_rng(1)
    imgs = [rng.integers(0, 255, (30, 40, 3), dtype=np.uint8) for _ in range(2)]
    ds = ListDataset(_annotations(), imgs, extras_=[{"depth": np.ones((30, 40), np.float32)},
                                                    {}])
    p = save_dataset(ds, tmp_path / "out", image_format="png", progress=False,
                     with_extras=True)
    back = load_coco(p)
    assert (tmp_path / "out" / "images" / "a.png").is_file()
    assert np.array_equal(back[0].image, imgs[0])
    assert np.array_equal(back[0].extras["depth"], np.ones((30, 40), np.float32))
    assert back[1].extras == {}


def test_save_dataset_rejects_image_size_mismatch(tmp_path):
    ds = ListDataset(_annotations()[:1], [np.zeros((5, 5, 3), np.uint8)])
    with pytest.raises(WorkbenchError, match="annotation says 40x30"):
        save_dataset(ds, tmp_path / "o", progress=False)


def test_detections_results_list_round_trip(tmp_path):
    gt = write_coco(_annotations(), tmp_path / "gt.json")
    preds = [[Box(1, 2, 10, 20, "door", score=0.9)], [Box(0, 0, 5, 5, "sign", score=0.1)]]
    p = write_detections(preds, tmp_path / "det.json", ground_truth=gt)
    doc = json.loads(p.read_text())
    assert doc[1] == {"image_id": 2, "category_id": 2, "bbox": [0, 0, 5, 5], "score": 0.1}
    back = load_detections(p, ground_truth=gt)
    assert [[(b.label, b.xywh, b.score) for b in bs] for bs in back] == \
        [[("door", (1, 2, 10, 20), 0.9)], [("sign", (0, 0, 5, 5), 0.1)]]


def test_detections_from_full_coco_file_are_matched_by_file_name(tmp_path):
    gt = write_coco(_annotations(), tmp_path / "gt.json")
    pred_anns = [Annotation("b.png", 40, 30, boxes=[Box(1, 1, 3, 3, "door", score=0.5)])]
    pred = write_coco(pred_anns, tmp_path / "pred.json")
    back = load_detections(pred, ground_truth=gt)
    assert back[0] == [] and back[1][0].score == 0.5


def test_detection_of_unknown_class_is_rejected(tmp_path):
    gt = write_coco(_annotations(), tmp_path / "gt.json")
    with pytest.raises(WorkbenchError, match="'cat' is not a ground-truth category"):
        write_detections([[Box(1, 1, 2, 2, "cat", score=1)], []], tmp_path / "d.json",
                         ground_truth=gt)


def test_detection_with_unknown_image_id_is_rejected(tmp_path):
    gt = write_coco(_annotations(), tmp_path / "gt.json")
    (tmp_path / "d.json").write_text(json.dumps(
        [{"image_id": 99, "category_id": 1, "bbox": [0, 0, 1, 1], "score": 1}]))
    with pytest.raises(WorkbenchError, match=r"d.json: detection \[0\]: image_id 99"):
        load_detections(tmp_path / "d.json", ground_truth=gt)


def test_missing_coco_file_names_the_file(tmp_path):
    with pytest.raises(WorkbenchError, match="nope.json: file not found"):
        load_coco(tmp_path / "nope.json")


def test_malformed_json_names_line(tmp_path):
    (tmp_path / "bad.json").write_text('{"images": [\n')
    with pytest.raises(WorkbenchError, match="bad.json: malformed JSON at line"):
        load_coco(tmp_path / "bad.json")


def test_annotation_with_unknown_category_is_rejected(tmp_path):
    doc = {"categories": [{"id": 1, "name": "door"}],
           "images": [{"id": 1, "file_name": "a.jpg", "width": 10, "height": 10}],
           "annotations": [{"id": 5, "image_id": 1, "category_id": 3, "bbox": [1, 1, 2, 2]}]}
    (tmp_path / "g.json").write_text(json.dumps(doc))
    with pytest.raises(WorkbenchError, match=r"annotations\[0\] \(id 5\): category_id 3"):
        load_coco(tmp_path / "g.json")


@pytest.mark.parametrize("bbox, msg", [([1, 1, 0, 2], "zero or negative size"),
                                       ([20, 20, 2, 2], "outside the 10x10 image")])
def test_bad_boxes_are_rejected_with_their_index(tmp_path, bbox, msg):
    doc = {"categories": [{"id": 1, "name": "door"}],
           "images": [{"id": 1, "file_name": "a.jpg", "width": 10, "height": 10}],
           "annotations": [{"image_id": 1, "category_id": 1, "bbox": bbox}]}
    (tmp_path / "g.json").write_text(json.dumps(doc))
    with pytest.raises(WorkbenchError, match=rf"g.json: box at annotations\[0\] .*{msg}"):
        load_coco(tmp_path / "g.json")


def test_box_crossing_border_is_clipped_and_flagged_partial(tmp_path):
    doc = {"categories": [{"id": 1, "name": "door"}],
           "images": [{"id": 1, "file_name": "a.jpg", "width": 10, "height": 10}],
           "annotations": [{"image_id": 1, "category_id": 1, "bbox": [5, 5, 10, 10]}]}
    (tmp_path / "g.json").write_text(json.dumps(doc))
    b = load_coco(tmp_path / "g.json").annotation(0).boxes[0]
    assert b.xywh == (5, 5, 5, 5) and b.partial


def test_corrupt_image_is_reported_when_indexed(tmp_path):
    write_coco([Annotation("a.jpg", 4, 4)], tmp_path / "gt.json")
    (tmp_path / "a.jpg").write_bytes(b"not an image")
    ds = load_coco(tmp_path / "gt.json")
    with pytest.raises(WorkbenchError, match="a.jpg: not a readable image"):
        ds[0]


@pytest.mark.parametrize("kind", ["gray", "rgba", "16bit"])
def test_gray_rgba_and_16bit_images_are_converted(tmp_path, kind):
    import cv2

    arr = {"gray": np.full((4, 5), 9, np.uint8), "rgba": np.full((4, 5, 4), 9, np.uint8),
           "16bit": np.full((4, 5), 9 * 257, np.uint16)}[kind]
    cv2.imwrite(str(tmp_path / "a.png"), arr)
    write_coco([Annotation("a.png", 5, 4)], tmp_path / "gt.json")
    im = load_coco(tmp_path / "gt.json")[0].image
    assert im.shape == (4, 5, 3) and im.dtype == np.uint8 and int(im[0, 0, 0]) == 9


def test_class_selection_with_unknown_name_suggests_a_match(tmp_path):
    p = write_coco(_annotations(), tmp_path / "gt.json")
    with pytest.raises(WorkbenchError, match="did you mean 'door'"):
        load_coco(p, classes=["dor"])


def test_class_renaming_keeps_only_mapped_classes(tmp_path):
    p = write_coco(_annotations(), tmp_path / "gt.json")
    ds = load_coco(p, classes={"door": "portal"})
    assert ds.classes == ["portal"] and ds.categories == ["portal"]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 30), st.floats(0, 20), st.floats(0.5, 10),
                          st.floats(0.5, 10)), max_size=6))
def test_round_trip_of_arbitrary_boxes_is_exact_to_a_millipixel(tmp_path_factory, boxes):
    d = tmp_path_factory.mktemp("rt")
    a = Annotation("x.jpg", 40, 30, boxes=[Box(*b, "door") for b in boxes])
    back = load_coco(write_coco([a], d / "g.json")).annotation(0).boxes
    assert len(back) == len(boxes)
    for b, r in zip(back, boxes):
        assert np.allclose(b.xywh, r, atol=2e-3)


def test_write_image_helper_is_usable(tmp_path):
    # the image root defaults to images/ next to the JSON file
    write_image(tmp_path / "images" / "a.png", np.zeros((3, 4, 3), np.uint8))
    write_coco([Annotation("a.png", 4, 3)], tmp_path / "gt.json")
    assert load_coco(tmp_path / "gt.json")[0].image.shape == (3, 4, 3)


def test_save_dataset_is_byte_identical_when_repeated(tmp_path):
    rng = np.random.default_rng(5)
    imgs = [rng.integers(0, 255, (30, 40, 3), dtype=np.uint8) for _ in range(2)]
    ds = ListDataset(_annotations(), imgs)
    a = save_dataset(ds, tmp_path / "a", progress=False)
    b = save_dataset(ds, tmp_path / "b", progress=False)
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a/images/a.jpg").read_bytes() == (tmp_path / "b/images/a.jpg").read_bytes()

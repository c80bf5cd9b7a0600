import json
import os

import cv2
import numpy as np
import pytest

from workbench import WorkbenchError
from workbench.fileio import atomic_write_json, atomic_write_text, read_json
from workbench.imageio import as_rgb_uint8, read_image, write_image


def test_read_image_returns_rgb_from_bgr_file(tmp_path):
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 2] = 255  # red in BGR
    cv2.imwrite(str(tmp_path / "r.png"), bgr)
    rgb = read_image(tmp_path / "r.png")
    assert rgb.shape == (4, 5, 3) and rgb.dtype == np.uint8
    assert rgb[0, 0].tolist() == [255, 0, 0]


def test_read_image_converts_gray_rgba_and_16_bit(tmp_path):
    cv2.imwrite(str(tmp_path / "g.png"), np.full((3, 3), 7, np.uint8))
    cv2.imwrite(str(tmp_path / "a.png"), np.full((3, 3, 4), 9, np.uint8))
    cv2.imwrite(str(tmp_path / "d.png"), np.full((3, 3), 65535, np.uint16))
    assert read_image(tmp_path / "g.png")[0, 0].tolist() == [7, 7, 7]
    assert read_image(tmp_path / "a.png").shape == (3, 3, 3)
    assert read_image(tmp_path / "d.png")[0, 0].tolist() == [255, 255, 255]


def test_read_image_names_corrupt_file(tmp_path):
    p = tmp_path / "bad.jpg"
    p.write_bytes(b"not an image at all")
    with pytest.raises(WorkbenchError, match="bad.jpg: not a readable image"):
        read_image(p)


def test_read_image_names_missing_file(tmp_path):
    with pytest.raises(WorkbenchError, match="missing.png: image file not found"):
        read_image(tmp_path / "missing.png")


def test_as_rgb_rejects_wrong_shape():
    with pytest.raises(WorkbenchError, match="image must be"):
        as_rgb_uint8(np.zeros((2, 2, 2), np.uint8))


def test_write_then_read_png_is_lossless(tmp_path):
    img = np.random.default_rng(0).integers(0, 256, (6, 7, 3), dtype=np.uint8)
    write_image(tmp_path / "x.png", img)
    assert np.array_equal(read_image(tmp_path / "x.png"), img)


def test_atomic_write_keeps_previous_version(tmp_path):
    p = tmp_path / "labels.json"
    atomic_write_json(p, {"v": 1})
    atomic_write_json(p, {"v": 2})
    assert json.loads(p.read_text()) == {"v": 2}
    assert json.loads((tmp_path / "labels.json.bak").read_text()) == {"v": 1}
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_atomic_write_where_folder_cannot_exist_fails_cleanly(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(WorkbenchError, match="cannot create folder"):
        atomic_write_text(blocker / "sub" / "a.txt", "y")
    assert blocker.read_text() == "x"


def test_read_json_names_malformed_file(tmp_path):
    p = tmp_path / "m.json"
    p.write_text('{"a": 1,,}')
    with pytest.raises(WorkbenchError, match="m.json: malformed JSON at line 1"):
        read_json(p)


def test_atomic_write_creates_files_with_the_umask_default_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "a.json", "{}")
    finally:
        os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o644


def test_atomic_write_keeps_the_mode_of_the_replaced_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("{}")
    p.chmod(0o640)
    atomic_write_text(p, "[]")
    assert p.stat().st_mode & 0o777 == 0o640

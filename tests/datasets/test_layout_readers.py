"""Hedau, York Urban, LSUN and folder readers on files written here and on real data."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io as sio

from workbench.annotation import FACE_CODES, Annotation, LayoutAnnotation
from workbench.datasets.folder import load_folder
from workbench.datasets.hedau import corners_from_face_map, load_hedau, read_hedau_labels
from workbench.datasets.lsun import load_lsun, write_lsun_json
from workbench.datasets.yorkurban import load_yorkurban, vp_from_york
from workbench.errors import WorkbenchError
from workbench.imageio import write_image

W, H = 40, 30


def _hedau_mat(path, *, cells=5, drop=None):
    """A room: left wall x<10, middle 10..30, right x>=30, floor y>=20 (Hedau's codes)."""
    fields = np.full((H, W), 2, np.uint8)  # middle
    fields[:, :10] = 4   # left
    fields[:, 30:] = 3   # right
    fields[20:, :] = 1   # floor
    labels = np.full((H, W), 1, np.uint8)  # labels file order: 1 middle
    labels[:, :10] = 2
    labels[:, 30:] = 3
    labels[20:, :] = 4
    labels[22:25, 15:20] = 6  # an object
    labels[0, 0] = 7
    g = np.empty((1, cells), dtype=object)
    polys = [np.array([[1, 21], [40, 21], [40, 30], [1, 30]], float),  # floor (1-based)
             np.array([[11, 1], [30, 1], [30, 20], [11, 20]], float),   # middle
             np.array([[31, 1], [40, 1], [40, 20], [31, 20]], float),   # right
             np.array([[1, 1], [10, 1], [10, 20], [1, 20]], float),     # left
             np.zeros((0, 0))]                                           # no ceiling
    for i in range(cells):
        g[0, i] = polys[i]
    d = {"gtPolyg": g, "fields": fields, "labels": labels}
    if drop:
        d.pop(drop)
    sio.savemat(path, d)


def test_hedau_codes_are_mapped_to_face_codes(tmp_path):
    _hedau_mat(tmp_path / "r_labels.mat")
    lay = read_hedau_labels(tmp_path / "r_labels.mat")
    assert lay.fields[0, 0] == FACE_CODES["left"] and lay.fields[0, 35] == FACE_CODES["right"]
    assert lay.fields[25, 5] == FACE_CODES["floor"] and lay.fields[5, 20] == FACE_CODES["middle"]
    assert lay.label_map[23, 16] == FACE_CODES["object"] and lay.label_map[0, 0] == 0
    assert lay.label_map[25, 5] == FACE_CODES["floor"] and lay.label_map[5, 5] == 2
    assert sorted(lay.polygons) == ["floor", "left", "middle", "right"]
    assert np.allclose(lay.polygons["floor"][0], [0, 20])  # 1-based -> 0-based


def test_hedau_corners_are_three_region_junctions(tmp_path):
    _hedau_mat(tmp_path / "r_labels.mat")
    c = read_hedau_labels(tmp_path / "r_labels.mat").corners
    expected = [[-0.5, 19.5], [9.5, -0.5], [9.5, 19.5], [29.5, -0.5], [29.5, 19.5],
                [39.5, 19.5]]
    assert np.allclose(c, expected)


def test_corners_from_face_map_fill_unlabelled_pixels_first():
    m = np.full((10, 10), 3, np.uint8)
    m[6:] = 1
    m[:, 5] = 0  # a gap line between faces does not create corners by itself
    assert len(corners_from_face_map(m)) == 2


def test_hedau_1x4_cell_is_accepted(tmp_path):
    _hedau_mat(tmp_path / "r_labels.mat", cells=4)
    assert "ceiling" not in read_hedau_labels(tmp_path / "r_labels.mat").polygons


def test_hedau_mat_with_unexpected_variables_names_them(tmp_path):
    _hedau_mat(tmp_path / "r_labels.mat", drop="gtPolyg")
    with pytest.raises(WorkbenchError, match=r"r_labels.mat: unexpected variables: lacks "
                                             r"\['gtPolyg'\], has \['fields', 'labels'\]"):
        read_hedau_labels(tmp_path / "r_labels.mat")


def test_corrupt_mat_file_is_named(tmp_path):
    (tmp_path / "r_labels.mat").write_bytes(b"not a mat file at all")
    with pytest.raises(WorkbenchError, match="r_labels.mat: not a readable MATLAB"):
        read_hedau_labels(tmp_path / "r_labels.mat")


def test_hedau_dataset_reads_images_lazily_and_checks_size(tmp_path):
    _hedau_mat(tmp_path / "r_labels.mat")
    write_image(tmp_path / "Images" / "r.jpg", np.zeros((H, W, 3), np.uint8))
    ds = load_hedau(tmp_path)
    assert len(ds) == 1 and ds.annotation(0).file_name == "Images/r.jpg"
    assert ds[0].image.shape == (H, W, 3)
    write_image(tmp_path / "Images" / "r.jpg", np.zeros((5, 5, 3), np.uint8))
    ds = load_hedau(tmp_path)
    with pytest.raises(WorkbenchError, match="r.jpg: image is 5x5 but its label maps are 40x30"):
        ds[0]


def test_hedau_empty_folder_is_an_error(tmp_path):
    with pytest.raises(WorkbenchError, match=r"no \*_labels.mat files"):
        load_hedau(tmp_path)


def test_real_hedau_loads_and_labels_agree_with_polygons(shared_data):
    ds = load_hedau(shared_data("hedau"), split="images")
    assert len(ds) == 209
    for i in range(0, 209, 40):
        a = ds.annotation(i)
        lay = a.layout
        assert lay.fields.shape == (a.height, a.width)
        raster = LayoutAnnotation(polygons=lay.polygons).face_map(a.width, a.height)
        ok = (raster > 0) & (lay.fields > 0)
        assert (raster[ok] == lay.fields[ok]).mean() > 0.9
        # the visible label map agrees with the empty-room map where both are faces
        both = (lay.label_map >= 1) & (lay.label_map <= 5) & (lay.fields > 0)
        assert (lay.label_map[both] == lay.fields[both]).mean() > 0.95
        assert 2 <= len(lay.corners) <= 10
    assert ds[0].image.shape[:2] == (ds.annotation(0).height, ds.annotation(0).width)


# --- York Urban -----------------------------------------------------------------


def _york(tmp_path, vp=None):
    sio.savemat(tmp_path / "cameraParameters.mat",
                {"focal": np.array([[6.0]]), "pixelSize": np.array([[0.01]]),
                 "pp": np.array([[320.0, 240.0]])})
    (tmp_path / "A").mkdir()
    write_image(tmp_path / "A" / "A.jpg", np.zeros((48, 64, 3), np.uint8))
    v = np.array([[1.0, 0, 0], [0, 0, 1], [0, 1, 0]]).T if vp is None else vp
    sio.savemat(tmp_path / "A" / "AGroundTruthVP_Orthogonal_CamParams.mat", {"vp_orthogonal": v})
    return tmp_path


def test_york_vp_columns_become_rows_with_y_down_and_vertical_first(tmp_path):
    ds = load_yorkurban(_york(tmp_path))
    lay = ds.annotation(0).layout
    assert lay.focal == pytest.approx(600.0)
    assert np.allclose(lay.vp, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert ds.annotation(0).extra["pp"] == [320.0, 240.0]


def test_york_bad_vp_matrix_names_the_file(tmp_path):
    _york(tmp_path, vp=np.ones((2, 3)))
    with pytest.raises(WorkbenchError, match="AGroundTruthVP_Orthogonal_CamParams.mat: "
                                             "vp_orthogonal must be a finite 3x3"):
        load_yorkurban(tmp_path)


def test_york_missing_camera_parameters(tmp_path):
    _york(tmp_path)
    (tmp_path / "cameraParameters.mat").unlink()
    with pytest.raises(WorkbenchError, match="cameraParameters.mat: MAT file not found"):
        load_yorkurban(tmp_path)


def test_vp_from_york_keeps_unit_length():
    from scipy.spatial.transform import Rotation

    D = vp_from_york(Rotation.random(random_state=3).as_matrix())
    assert np.allclose(np.linalg.norm(D, axis=1), 1) and np.allclose(D @ D.T, np.eye(3))


def test_real_york_urban_loads(shared_data):
    ds = load_yorkurban(shared_data("yorkurban"))
    assert len(ds) == 51
    lay = ds.annotation(0).layout
    assert lay.focal == pytest.approx(674.9, abs=0.1)
    assert np.allclose(lay.vp @ lay.vp.T, np.eye(3), atol=1e-3)
    assert abs(lay.vp[0, 1]) > 0.9  # the vertical first


# --- LSUN -------------------------------------------------------------------------


def test_lsun_json_round_trip(tmp_path):
    pts = [[40, 30], [0, 40], [42, 0], [63, 38]]  # type 4, 0-based pixels
    a = Annotation("x.jpg", 64, 48, layout=LayoutAnnotation(corners=pts, room_type=4),
                   tags=["bedroom"])
    p = write_lsun_json([a], tmp_path / "val.json")
    assert json.loads(p.read_text())["images"][0]["point"][0] == [41, 31]  # 1-based
    ds = load_lsun(p)
    b = ds.annotation(0)
    assert (b.width, b.height) == (64, 48) and b.layout.room_type == 4
    assert np.allclose(b.layout.corners, pts) and b.tags == ["bedroom"]
    assert sorted(b.layout.polygons) == ["floor", "middle", "right"]


def test_lsun_toolkit_mat_struct_is_read(tmp_path):
    rec = np.zeros((1, 2), dtype=[("image", object), ("scene", object), ("type", object),
                                  ("point", object), ("resolution", object)])
    pts = np.array([[40.0, 15], [1, 8], [64, 10], [41, 35], [1, 44], [64, 42]])  # type 5
    rec[0, 0] = ("img1", "bedroom", np.array([[5]]), pts, np.array([[48, 64]]))
    rec[0, 1] = ("img2", "office", np.array([[0]]), np.zeros((8, 2)), np.array([[100, 200]]))
    sio.savemat(tmp_path / "training.mat", {"training": rec})
    write_image(tmp_path / "images" / "img1.jpg", np.zeros((48, 64, 3), np.uint8))
    with pytest.warns(UserWarning, match=r"record 1 \(img2\): LSUN type 0: key points .* coincide"):
        ds = load_lsun(tmp_path / "training.mat")  # img2's points all coincide
    assert len(ds) == 2
    assert ds.annotation(0).layout.room_type == 5 and ds.annotation(1).width == 200
    assert np.allclose(ds.annotation(0).layout.corners, pts - 1)  # 1-based -> 0-based
    assert len(ds.annotation(0).layout.polygons) == 4 and not ds.annotation(1).layout.polygons
    assert ds[0].image.shape == (48, 64, 3)


def test_lsun_type_out_of_range_is_rejected(tmp_path):
    (tmp_path / "v.json").write_text(json.dumps([{"image": "a", "type": 12, "point": [],
                                                  "resolution": [4, 4]}]))
    with pytest.raises(WorkbenchError, match=r"v.json: record 0 \(a\): layout type 12"):
        load_lsun(tmp_path / "v.json")


def test_lsun_mat_without_struct_is_rejected(tmp_path):
    sio.savemat(tmp_path / "t.mat", {"foo": np.zeros(3)})
    with pytest.raises(WorkbenchError, match=r"t.mat: unexpected variables \['foo'\]"):
        load_lsun(tmp_path / "t.mat")


# --- folder -----------------------------------------------------------------------


def test_folder_lists_images_recursively(tmp_path):
    write_image(tmp_path / "b.png", np.zeros((4, 5, 3), np.uint8))
    write_image(tmp_path / "sub" / "a.jpg", np.zeros((6, 7, 3), np.uint8))
    (tmp_path / "notes.txt").write_text("x")
    ds = load_folder(tmp_path)
    assert [a.file_name for a in ds.annotations()] == ["b.png", "sub/a.jpg"]
    assert ds[1].image.shape == (6, 7, 3)
    assert len(load_folder(tmp_path, recursive=False)) == 1


def test_folder_without_images_is_an_error(tmp_path):
    with pytest.raises(WorkbenchError, match="no image files"):
        load_folder(tmp_path)


def test_real_york_urban_directions_point_where_the_image_edges_converge(shared_data):
    """The y-up -> y-down conversion: long edges must aim at one of the three VPs."""
    import cv2

    from workbench.imageio import read_image

    ds = load_yorkurban(shared_data("yorkurban"))
    for i in (0, 10, 30):
        a = ds.annotation(i)
        gray = cv2.cvtColor(read_image(ds.paths[i]), cv2.COLOR_RGB2GRAY)
        edges = cv2.Canny(cv2.GaussianBlur(gray, (5, 5), 1.5), 50, 150)
        segs = cv2.HoughLinesP(edges, 1, np.pi / 360, 40, minLineLength=40, maxLineGap=2)
        segs = segs.reshape(-1, 4).astype(float)
        f, (px, py) = a.layout.focal, a.extra["pp"]
        vps = (np.array([[f, 0, px], [0, f, py], [0, 0, 1]]) @ a.layout.vp.T).T
        mid = (segs[:, :2] + segs[:, 2:]) / 2
        d = segs[:, 2:] - segs[:, :2]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        best = np.full(len(segs), 90.0)
        for v in vps:
            u = v[None, :2] - mid * v[2]
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            best = np.minimum(best, np.degrees(np.arccos(np.clip(np.abs((u * d).sum(1)), 0, 1))))
        assert (best < 2).mean() > 0.7, f"{a.file_name}: VP convention off"

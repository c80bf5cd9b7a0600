import numpy as np
import pytest

from workbench.acf.detect import nms
from workbench.acf.prior import gate_mask, layout_confidences, overlay_image, prior_channels
from workbench.acf.shapes import assign_shapes, cluster_aspects, shape_specs
from workbench.annotation import LayoutAnnotation
from workbench.errors import WorkbenchError


def test_door_aspects_from_0_1_to_0_8_get_models_at_most_1_5x_apart():
    r = np.random.default_rng(0)
    aspects = np.exp(r.uniform(np.log(0.1), np.log(0.8), 200))
    centres, assign = cluster_aspects(aspects)
    # 2-98 % of the log-uniform aspects span 0.96 * ln 8 = 2.0 -> ceil(2.0 / ln 1.5) = 5
    assert len(centres) == 5
    assert np.all(np.diff(centres) > 0)
    assert set(assign.tolist()) == set(range(5))
    # every box is within 1.5x of its model's aspect
    ratio = np.exp(np.abs(np.log(aspects) - np.log(centres[assign])))
    assert ratio.max() < 1.5
    assert len(cluster_aspects(aspects, max_shapes=3)[0]) == 3


def test_narrow_spread_gives_one_model_and_few_boxes_cap_the_count():
    assert len(cluster_aspects(np.full(50, 0.4))[0]) == 1
    assert len(cluster_aspects(np.array([0.1, 0.8, 0.3] * 10), n_shapes=3)[0]) == 3
    assert len(cluster_aspects(np.array([0.1, 0.8, 0.3] * 10), n_shapes=3,
                               min_per_shape=20)[0]) == 1


def test_specs_have_the_area_and_padding_in_shrink_multiples():
    wh = np.array([[20, 100], [22, 100], [60, 100], [62, 100]] * 10, float)
    specs, assign = shape_specs("door", wh, object_training_size=48, n_shapes=2)
    assert len(specs) == 2
    for s in specs:
        assert s.model_ds[0] % 4 == 0 and s.model_ds[1] % 4 == 0
        assert s.model_ds_pad[0] > s.model_ds[0] and s.model_ds_pad[1] > s.model_ds[1]
        assert abs(np.sqrt(s.model_ds[0] * s.model_ds[1]) - 48) < 6
    np.testing.assert_array_equal(assign_shapes(specs, wh), assign)


def test_nms_uses_the_smaller_area():
    # a small box inside a big one: IoU is low but the overlap over the smaller area is 1
    b = np.array([[0, 0, 100, 100], [10, 10, 20, 20]], float)
    assert nms(b, np.array([0.5, 0.9])).tolist() == [1]
    assert nms(b, np.array([0.5, 0.9]), overlap=1.0).tolist() == [1, 0]


def _room(h=60, w=80):
    lm = np.full((h, w), 3, np.uint8)  # middle wall
    lm[:10] = 5  # ceiling
    lm[45:] = 1  # floor
    return lm


def test_layout_confidences_from_label_map_and_annotation_agree():
    lm = _room()
    a = layout_confidences(lm, lm.shape)
    b = layout_confidences(LayoutAnnotation(label_map=lm), lm.shape)
    np.testing.assert_array_equal(a, b)
    pc = prior_channels(a)
    assert pc[50, 5].tolist() == [1, 0, 0] and pc[20, 5].tolist() == [0, 1, 0]


def test_layout_of_wrong_type_is_an_error():
    with pytest.raises(WorkbenchError, match="layout must be"):
        layout_confidences("floor", (4, 4))


def test_overlay_is_a_50_50_blend():
    img = np.full((60, 80, 3), 100, np.uint8)
    out = overlay_image(img, layout_confidences(_room(), (60, 80)))
    assert out[50, 0].tolist() == [178, 50, 50]  # floor colour red
    np.testing.assert_array_equal(overlay_image(img, np.zeros((60, 80, 6), np.float32)), img)


def test_gating_passes_everything_when_the_layout_was_not_found():
    door = np.array([[10, 15, 10, 32], [10, 0, 10, 8]], float)
    not_found = np.full((60, 80, 6), 1 / 6, np.float32)  # what recover() gives then
    assert gate_mask(door, not_found, "door").all()
    assert gate_mask(door, np.zeros((60, 80, 6), np.float32), "text").all()
    everything_ceiling = np.zeros((60, 80, 6), np.float32)
    everything_ceiling[..., 4] = 1  # uniform, but it does say where doors cannot be
    assert not gate_mask(door, everything_ceiling, "door").any()


def test_an_object_before_the_wall_counts_as_wall_for_the_door_centre():
    lm = _room()
    lm[15:47, 10:20] = 6  # the surface labeller calls the door leaf an object
    conf = layout_confidences(lm, (60, 80))
    door = np.array([[10, 15, 10, 32]], float)
    assert gate_mask(door, conf, "door").tolist() == [True]
    lm[15:47, 10:20] = 1  # but a "door" whose centre is floor is still dropped
    assert gate_mask(door, layout_confidences(lm, (60, 80)), "door").tolist() == [False]


def test_gating_keeps_doors_on_walls_standing_on_the_floor():
    conf = layout_confidences(_room(), (60, 80))
    boxes = np.array([[10, 15, 10, 32],   # on the wall, bottom at the floor line: kept
                      [10, 0, 10, 8],     # on the ceiling: dropped
                      [10, 12, 10, 10],   # on the wall but floating: dropped
                      [40, 28, 10, 32]],  # cut by the image bottom: kept
                     float)
    assert gate_mask(boxes, conf, "door").tolist() == [True, False, False, True]
    assert gate_mask(boxes, conf, "text").tolist() == [True, False, True, True]
    assert gate_mask(boxes, conf, "sign").all()

import json

import numpy as np
import pytest

from workbench.errors import WorkbenchError
from workbench.layout.model_io import FORMAT_VERSION, load_model, save_model
from workbench.layout.scoring import n_features


def test_round_trip_keeps_trees_scorer_and_options(room_model, tmp_path):
    p = save_model(room_model, tmp_path / "m.npz")
    m = load_model(p)
    x = np.random.default_rng(0).normal(size=(20, n_features()))
    np.testing.assert_array_equal(m.scorer.score(x), room_model.scorer.score(x))
    assert m.options == room_model.options
    assert m.meta["format_version"] == FORMAT_VERSION
    with np.load(p, allow_pickle=False) as z:  # no object arrays: loading runs no code
        assert all(z[k].dtype != object for k in z.files)


def test_newer_format_version_is_refused(room_model, tmp_path):
    p = save_model(room_model, tmp_path / "m.npz")
    meta = json.loads(p.with_suffix(".json").read_text())
    meta["format_version"] = FORMAT_VERSION + 1
    p.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="newer than this workbench"):
        load_model(p)


def test_missing_metadata_is_named(room_model, tmp_path):
    p = save_model(room_model, tmp_path / "m.npz")
    p.with_suffix(".json").unlink()
    with pytest.raises(WorkbenchError, match="m.json missing"):
        load_model(p)


def test_missing_model_file_says_how_to_train(tmp_path):
    with pytest.raises(WorkbenchError, match="train-layout"):
        load_model(tmp_path / "nope.npz")


def test_corrupt_npz_is_reported(room_model, tmp_path):
    p = save_model(room_model, tmp_path / "m.npz")
    p.write_bytes(b"not a zip")
    with pytest.raises(WorkbenchError, match="corrupt"):
        load_model(p)


def test_unknown_option_in_metadata_is_an_error(room_model, tmp_path):
    p = save_model(room_model, tmp_path / "m.npz")
    meta = json.loads(p.with_suffix(".json").read_text())
    meta["options"]["refine_round"] = 3
    p.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="did you mean 'refine_rounds'"):
        load_model(p)

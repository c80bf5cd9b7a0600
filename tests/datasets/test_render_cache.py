"""The disk cache of rendered synthetic samples (workbench.datasets.render_cache)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Annotation, Box, LayoutAnnotation
from workbench.datasets import load, render_cache, synth
from workbench.errors import WorkbenchError

SIZE = {"width": 64, "height": 48}
PRESET_KW = {"corridor": {"frames_per_sequence": 3}, "rooms": {}, "doors": {},
             "plates-signs": {"crop": 32}}


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.delenv(render_cache.ENV, raising=False)
    render_cache.set_directory(tmp_path)
    yield tmp_path
    render_cache.set_directory(None)


@pytest.fixture
def no_cache(monkeypatch):
    monkeypatch.delenv(render_cache.ENV, raising=False)
    render_cache.set_directory(None)


def _no_rendering(ds: synth.SynthDataset) -> synth.SynthDataset:
    """Make ``ds`` fail if it builds a scene (i.e. renders anything)."""
    def fail(i):
        raise AssertionError(f"sample {i} was rendered, not read from the cache")

    ds._scene = fail  # type: ignore[method-assign]
    return ds


def _assert_arrays(a, b) -> None:
    assert (a is None) == (b is None)
    if a is not None:
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def assert_same_annotation(a: Annotation, b: Annotation) -> None:
    assert (a.file_name, a.width, a.height, a.tags) == (b.file_name, b.width, b.height, b.tags)
    assert a.extra == b.extra
    assert a.boxes == b.boxes
    assert (a.layout is None) == (b.layout is None)
    if a.layout is not None:
        la, lb = a.layout, b.layout
        assert (la.room_type, la.focal) == (lb.room_type, lb.focal)
        assert list(la.polygons) == list(lb.polygons)
        for face in la.polygons:
            _assert_arrays(la.polygons[face], lb.polygons[face])
        for name in ("corners", "vp", "fields", "label_map"):
            _assert_arrays(getattr(la, name), getattr(lb, name))


def _assert_same_extras(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        _assert_arrays(a[k], b[k])


@pytest.mark.parametrize("preset", synth.PRESETS)
def test_cached_samples_equal_rendered_ones_on_every_preset(preset, cache_dir, monkeypatch):
    kw = {**SIZE, **PRESET_KW[preset]}
    render_cache.set_directory(None)
    plain = synth.load(preset, n=3, seed=4, **kw)
    want = [plain[i] for i in range(3)]
    want_sparse = [synth.load(preset, n=3, seed=4, **kw).annotation(i) for i in range(3)]

    render_cache.set_directory(cache_dir)
    writer = synth.load(preset, n=3, seed=4, **kw)  # annotation first, then image, as training
    for i in range(3):
        assert_same_annotation(writer.annotation(i), want_sparse[i])
        np.testing.assert_array_equal(writer.image(i), want[i].image)
    for i in range(3):
        writer[i]  # dense maps written from the renderings held in memory
    reader = _no_rendering(synth.load(preset, n=3, seed=4, **kw))
    for i in range(3):
        assert_same_annotation(reader.annotation(i), want_sparse[i])
        image = reader.image(i)
        assert image.dtype == np.uint8 and image.shape == want[i].image.shape
        assert image.flags.writeable
        np.testing.assert_array_equal(image, want[i].image)
        sample = reader[i]
        np.testing.assert_array_equal(sample.image, want[i].image)
        assert_same_annotation(sample.annotation, want[i].annotation)
        _assert_same_extras(sample.extras, want[i].extras)
        _assert_same_extras(reader.extras(i), want[i].extras)


def test_getitem_alone_writes_every_entry(cache_dir):
    first = load("synth:rooms?n=2&seed=9&width=64&height=48")
    want = [first[i] for i in range(2)]
    reader = _no_rendering(load("synth:rooms?n=2&seed=9&width=64&height=48"))
    for i in range(2):
        got = reader[i]
        np.testing.assert_array_equal(got.image, want[i].image)
        assert_same_annotation(got.annotation, want[i].annotation)
        assert_same_annotation(reader.annotation(i),
                               load("synth:rooms?n=2&seed=9&width=64&height=48",
                                    ).annotation(i))


@pytest.mark.parametrize("preset", synth.PRESETS)
def test_samples_do_not_depend_on_n_for_any_preset(preset, no_cache):
    kw = {**SIZE, **PRESET_KW[preset]}
    small, large = synth.load(preset, n=2, seed=11, **kw), synth.load(preset, n=5, seed=11, **kw)
    for i in range(2):
        assert_same_annotation(small.annotation(i), large.annotation(i))
        np.testing.assert_array_equal(small.image(i), large.image(i))


def test_data_sets_of_other_n_share_entries(cache_dir):
    large = load("synth:doors?n=4&seed=3&width=64&height=48")
    images = [large.image(i) for i in range(4)]
    small = _no_rendering(load("synth:doors?n=2&seed=3&width=64&height=48"))
    for i in range(2):
        np.testing.assert_array_equal(small.image(i), images[i])
        small.annotation(i)


def test_key_changes_with_every_part_of_the_identity(no_cache, monkeypatch):
    def key(preset="doors", i=0, n=1, **kw):
        return synth.load(preset, n=n, **{"seed": 0, **SIZE, **kw})._identity, i

    base = render_cache.sample_key(*key())
    variants = [key(i=1), key(seed=1), key(width=65), key(height=49), key(realism="fast"),
                key(visibility="full"), key("rooms"), key("plates-signs"),
                key("plates-signs", crop=32)]
    keys = {render_cache.sample_key(*v) for v in variants}
    assert base not in keys and len(keys) == len(variants)
    assert render_cache.sample_key(*key()) == base
    assert render_cache.sample_key(*key(n=7)) == base  # n is not part of the key
    monkeypatch.setattr(render_cache, "source_fingerprint", lambda: "changed renderer")
    assert render_cache.sample_key(*key()) != base


def test_another_process_reads_the_entries_without_rendering(cache_dir):
    spec = "synth:doors?n=2&seed=12&width=64&height=48"
    ds = load(spec)
    want = [ds.image(i) for i in range(2)]
    out = cache_dir / "child.npy"
    code = (
        "import sys, numpy as np\n"
        "from workbench.datasets import load, render_cache\n"
        f"ds = load({spec!r})\n"
        "ds._scene = None  # any rendering fails\n"
        "np.save(sys.argv[1], np.stack([ds.image(i) for i in range(2)]))\n"
        "assert ds.annotation(1).file_name == 'doors_000001.jpg'\n"
        "assert render_cache.counters()['image_hits'] == 2\n")
    env = {**os.environ, render_cache.ENV: str(cache_dir), "PYTHONHASHSEED": "123"}
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env, timeout=120)
    np.testing.assert_array_equal(np.load(out), np.stack(want))


def test_source_fingerprint_is_a_stable_sha1():
    fp = render_cache.source_fingerprint()
    assert len(fp) == 40 and int(fp, 16) >= 0
    render_cache.source_fingerprint.cache_clear()
    assert render_cache.source_fingerprint() == fp


def test_off_by_default_and_env_var_switches_it_on(tmp_path, monkeypatch):
    monkeypatch.delenv(render_cache.ENV, raising=False)
    render_cache.set_directory(None)
    assert render_cache.directory() is None
    ds = load("synth:rooms?n=1&seed=1&width=32&height=24")
    ds.image(0)
    assert ds._key(0) is None and not any(tmp_path.iterdir())
    monkeypatch.setenv(render_cache.ENV, str(tmp_path / "env"))
    assert render_cache.directory() == tmp_path / "env"
    load("synth:rooms?n=1&seed=1&width=32&height=24").image(0)
    assert len(list((tmp_path / "env").rglob("*.png"))) == 1
    render_cache.set_directory(tmp_path / "explicit")  # set_directory wins over the env var
    assert render_cache.directory() == tmp_path / "explicit"
    render_cache.set_directory(None)


@pytest.mark.parametrize("kind", ["image", "annotation", "dense"])
@pytest.mark.parametrize("damage", ["truncate", "garble", "empty"])
def test_corrupt_entries_are_rendered_again_and_overwritten(kind, damage, cache_dir):
    spec = "synth:doors?n=1&seed=6&width=64&height=48"
    want = load(spec)[0]
    key = load(spec)._key(0)
    path = render_cache.entry_paths(key)[kind]
    good = path.read_bytes()
    bad = {"truncate": good[: len(good) // 2], "empty": b"",
           "garble": good[:40] + bytes(255 - c for c in good[40:80]) + good[80:]}[damage]
    path.write_bytes(bad)
    before = render_cache.counters().get("corrupt", 0)
    with pytest.warns(RuntimeWarning, match="corrupt"):
        if kind == "annotation":
            got_ann = load(spec).annotation(0)
        else:
            got = load(spec)[0]
    if kind == "annotation":
        assert_same_annotation(got_ann, load(spec).annotation(0))
    else:
        np.testing.assert_array_equal(got.image, want.image)
        assert_same_annotation(got.annotation, want.annotation)
        _assert_same_extras(got.extras, want.extras)
    assert render_cache.counters().get("corrupt", 0) > before
    assert path.read_bytes() == good  # re-rendered entries are the same bytes
    reader = _no_rendering(load(spec))
    np.testing.assert_array_equal(reader[0].image, want.image)


def test_a_file_as_the_cache_folder_is_an_error(tmp_path):
    f = tmp_path / "cache.txt"
    f.write_text("not a folder")
    with pytest.raises(WorkbenchError, match="cache.txt: the render cache folder is a file"):
        render_cache.set_directory(f)
    assert render_cache.directory() != f


def test_an_unwritable_cache_warns_and_still_returns_the_sample(tmp_path, no_cache):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a folder is needed")
    spec = "synth:rooms?n=1&seed=5&width=32&height=24"
    want = load(spec).image(0)
    render_cache.set_directory(blocker / "cache")
    try:
        with pytest.warns(RuntimeWarning, match="stays uncached"):
            got = load(spec).image(0)
    finally:
        render_cache.set_directory(None)
    np.testing.assert_array_equal(got, want)


def test_an_entry_under_another_key_is_not_trusted(cache_dir):
    a = load("synth:rooms?n=2&seed=2&width=32&height=24")
    a.annotation(0), a.annotation(1)
    k0, k1 = a._key(0), a._key(1)
    p0, p1 = (render_cache.entry_paths(k)["annotation"] for k in (k0, k1))
    p1.write_bytes(p0.read_bytes())
    with pytest.warns(RuntimeWarning, match="another sample"):
        assert render_cache.load_annotation(k1) is None
    assert render_cache.load_annotation(k0) is not None


def test_an_image_of_the_wrong_size_is_not_trusted(cache_dir):
    key = "ab" * 20
    render_cache.save_image(key, np.zeros((10, 12, 3), np.uint8))
    assert render_cache.load_image(key, (10, 12)).shape == (10, 12, 3)
    with pytest.warns(RuntimeWarning, match="corrupt"):
        assert render_cache.load_image(key, (12, 10)) is None


def test_concurrent_writes_of_one_entry_never_expose_a_partial_file(cache_dir):
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    key = "cd" * 20
    stop = threading.Event()

    def writer():
        while not stop.is_set():
            render_cache.save_image(key, image)

    render_cache.save_image(key, image)
    threads = [threading.Thread(target=writer) for _ in range(2)]
    for t in threads:
        t.start()
    try:
        seen = 0
        for _ in range(200):
            got = render_cache.load_image(key, (48, 64))
            if got is not None:
                np.testing.assert_array_equal(got, image)
                seen += 1
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert seen == 200
    assert not list(cache_dir.rglob("*.tmp"))


_scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                     st.floats(allow_nan=False), st.text(max_size=5),
                     st.integers(0, 255).map(np.uint8),
                     st.floats(width=32, allow_nan=False).map(np.float32))
_keys = st.text(max_size=6).filter(lambda k: not k.startswith("__wb_"))
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.lists(inner, max_size=3).map(tuple),
                            st.dictionaries(_keys, inner, max_size=3)),
    max_leaves=8)


def _same_value(a, b) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same_value(a[k], b[k]) for k in a)
    if isinstance(a, np.generic):
        return a.dtype == b.dtype and a == b
    return a == b


@settings(max_examples=60, deadline=None)
@given(extra=st.dictionaries(_keys, _values, max_size=4),
       box_extra=st.dictionaries(_keys, _values, max_size=3),
       corners=st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)), max_size=4))
def test_annotations_round_trip_exactly_with_their_types(extra, box_extra, corners):
    lay = LayoutAnnotation(polygons={"floor": np.array([[0, 40.5], [63, 40.25], [63, 47]])},
                           corners=np.array(corners, float).reshape(-1, 2), room_type=5,
                           vp=np.eye(3), focal=55.5)
    a = Annotation("x.jpg", 64, 48, boxes=[Box(1, 2, 3.5, 4, "door", partial=True,
                                               visible_fraction=0.5, extra=box_extra)],
                   layout=lay, tags=["synthetic"], extra=extra)
    b = render_cache.decode_annotation(render_cache.encode_annotation(a, "k"), "k")
    assert_same_annotation(a, b)
    assert _same_value(a.extra, b.extra) and _same_value(a.boxes[0].extra, b.boxes[0].extra)


def test_an_annotation_that_cannot_be_stored_exactly_is_not_cached(cache_dir):
    a = Annotation("x.jpg", 4, 3, extra={"when": {1, 2}})
    with pytest.raises(TypeError, match="set"):
        render_cache.encode_annotation(a)
    render_cache.save_annotation("ef" * 20, a)
    assert render_cache.load_annotation("ef" * 20) is None
    assert not list(cache_dir.rglob("*.npz"))
    with pytest.raises(TypeError, match="keys"):
        render_cache.encode_annotation(Annotation("x.jpg", 4, 3, extra={"m": {1: 2}}))

"""Samples read from several threads, as training does (regression).

The data set keeps small LRU caches of renderers and ground-truth renderings; a
rendering whose renderer another thread had evicted was shaded by a new renderer
and failed ("shade() needs a rendering made by this renderer"). With the disk
render cache on, the threads also read and write the same entries.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from workbench.datasets import load, render_cache

SPEC = "synth:doors?n=40&seed=0&width=96&height=72"


@pytest.mark.parametrize("disk_cache", [False, True], ids=["memory only", "render cache"])
def test_threads_reading_annotations_then_images_get_the_same_pixels(disk_cache, tmp_path,
                                                                      monkeypatch):
    monkeypatch.delenv(render_cache.ENV, raising=False)
    render_cache.set_directory(tmp_path if disk_cache else None)
    ds = load(SPEC)

    def job(i: int) -> np.ndarray:
        ds.annotation(i)
        return ds.image(i)

    try:
        with ThreadPoolExecutor(4) as ex:
            images = list(ex.map(job, list(range(40)) * 2))
    finally:
        render_cache.set_directory(None)
    if disk_cache:
        assert len(list(tmp_path.rglob("*.png"))) == 40  # every image was written once
    fresh = load(SPEC)  # rendered again, never read from the cache
    for i in (0, 17, 39):
        np.testing.assert_array_equal(images[i], fresh.image(i))
        np.testing.assert_array_equal(images[40 + i], images[i])

"""Samples read from several threads, as training does (regression).

The data set keeps small LRU caches of renderers and ground-truth renderings; a
rendering whose renderer another thread had evicted was shaded by a new renderer
and failed ("shade() needs a rendering made by this renderer").
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from workbench.datasets import load

SPEC = "synth:doors?n=40&seed=0&width=96&height=72"


def test_threads_reading_annotations_then_images_get_the_same_pixels():
    ds = load(SPEC)

    def job(i: int) -> np.ndarray:
        ds.annotation(i)
        return ds.image(i)

    with ThreadPoolExecutor(4) as ex:
        images = list(ex.map(job, list(range(40)) * 2))
    fresh = load(SPEC)
    for i in (0, 17, 39):
        np.testing.assert_array_equal(images[i], fresh.image(i))
        np.testing.assert_array_equal(images[40 + i], images[i])

"""workbench.datasets.concat: several data sets as one, images read from their part."""

import numpy as np
import pytest

from workbench.annotation import Annotation, Box
from workbench.datasets import ListDataset, concat
from workbench.errors import WorkbenchError


def _part(name: str, n: int, value: int) -> ListDataset:
    anns = [Annotation(f"{name}{i}.png", 4, 3, boxes=[Box(0, 0, 2, 2, "door")]) for i in range(n)]
    return ListDataset(anns, lambda i: np.full((3, 4, 3), value + i, np.uint8), name=name)


def test_concat_keeps_order_and_reads_each_image_from_its_part():
    ab = concat([_part("a", 2, 10), _part("b", 3, 20)])
    assert len(ab) == 5 and ab.name == "a+b"
    assert [ab.annotation(i).file_name for i in range(5)] == ["a0.png", "a1.png", "b0.png",
                                                               "b1.png", "b2.png"]
    assert [int(ab.image(i)[0, 0, 0]) for i in range(5)] == [10, 11, 20, 21, 22]
    assert ab.class_counts()["door"] == 5


def test_concat_of_one_is_the_set_itself_and_of_none_an_error():
    a = _part("a", 1, 0)
    assert concat([a]) is a
    with pytest.raises(WorkbenchError, match="at least one"):
        concat([])

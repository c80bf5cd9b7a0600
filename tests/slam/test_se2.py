import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim2d.slam.se2 import compose, inverse, relative, to_matrix, transform_points

pose = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi)).map(np.array)


@settings(max_examples=60, deadline=None)
@given(pose, pose)
def test_compose_matches_homogeneous_matrices(a, b):
    m = to_matrix(a) @ to_matrix(b)
    c = compose(a, b)
    assert np.allclose(to_matrix(c), m, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(pose, pose)
def test_inverse_and_relative_undo_compose(a, b):
    assert np.allclose(compose(a, inverse(a)), 0, atol=1e-9)
    r = relative(a, b)
    c = compose(a, r)
    assert np.allclose(c[:2], b[:2], atol=1e-7)
    assert abs(np.angle(np.exp(1j * (c[2] - b[2])))) < 1e-9


def test_transform_points_rotates_then_translates():
    p = transform_points([1.0, 2.0, np.pi / 2], np.array([[1.0, 0.0]]))
    assert np.allclose(p, [[1.0, 3.0]])

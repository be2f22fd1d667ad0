"""solvers.geometry's written-out vector helpers give numpy's own bits (the solvers' regression data is bit-exact)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from solvers.geometry import cross, norm
from solvers.rig import normalized

COORD = st.one_of(st.floats(-1e3, 1e3, allow_subnormal=False), st.sampled_from([0.0, -0.0, 1.0, -1.0]))
VECTORS = hnp.arrays(
    np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=5).map(lambda s: (*s[:-1], 3)), elements=COORD
)


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint64)


@given(VECTORS, st.data())
def test_norm_and_cross_are_numpys_bits(a: np.ndarray, data: st.DataObject) -> None:
    b = data.draw(hnp.arrays(np.float64, a.shape, elements=COORD))
    np.testing.assert_array_equal(bits(norm(a)), bits(np.linalg.norm(a, axis=-1)))
    np.testing.assert_array_equal(bits(cross(a, b)), bits(np.cross(a, b)))
    one = a[(0,) * (a.ndim - 1)]  # a single vector against the batch
    np.testing.assert_array_equal(bits(cross(one, b)), bits(np.cross(one, b)))


@given(VECTORS)
def test_normalized_is_the_quotient_by_numpys_norm(v: np.ndarray) -> None:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    safe = n > 1e-12
    expected = np.where(safe, v / np.where(safe, n, 1.0), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(bits(normalized(v)), bits(expected))


def test_a_callable_fallback_is_made_only_when_a_vector_needs_it() -> None:
    made = []

    def fallback() -> np.ndarray:
        made.append(1)
        return np.array([1.0, 0.0, 0.0])

    v = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(normalized(v[:1], fallback=fallback), [[0.6, 0.8, 0.0]])
    assert not made
    np.testing.assert_array_equal(normalized(v, fallback=fallback), normalized(v, fallback=np.array([1.0, 0.0, 0.0])))
    assert made == [1]

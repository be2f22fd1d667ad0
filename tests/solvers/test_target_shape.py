"""A target's capsule when the scene does not give it (solvers.scene.target_shape)."""

from __future__ import annotations

import numpy as np
import pytest

from solvers.scene.target_shape import HALF_HEIGHT, RADIUS, target_mesh, target_size


def test_given_sizes_win_and_the_rest_come_from_the_mesh_or_the_built_in_target():
    assert target_size(0.5, 0.2, (4.0, 4.0, 4.0)) == (0.5, 0.2)
    assert target_size(None, None, (0.4, 0.6, 1.7)) == pytest.approx((0.85, 0.3))
    assert target_size(None, 0.1, (0.4, 0.6, 1.7)) == pytest.approx((0.85, 0.1))
    assert target_size(None, None, None) == (HALF_HEIGHT, RADIUS)  # an empty has no size
    assert target_size(None, None, (0.0, 0.0, 0.0)) == (HALF_HEIGHT, RADIUS)


@pytest.mark.parametrize(("radius", "half_height"), [(RADIUS, HALF_HEIGHT), (0.3, 0.1)])
def test_the_drawn_capsule_stands_on_the_origin_as_tall_as_the_target(radius, half_height):
    vertices = target_mesh(radius, half_height).vertices
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    assert vertices[:, 2].max() == pytest.approx(max(2 * half_height, 2 * radius))
    assert np.hypot(vertices[:, 0], vertices[:, 1]).max() == pytest.approx(radius)

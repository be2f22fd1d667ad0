"""The built-in fighter's rest pose, checked without Blender."""

import numpy as np
import pytest

from solvers.rig import REQUIRED_ROLES
from solvers.scene.fighter_rig import fighter_bones, fighter_rig


def test_every_required_role_is_mapped():
    rig = fighter_rig()
    assert all(rig.has_role(role) for role in REQUIRED_ROLES)


@pytest.mark.parametrize("height", [1.5, 1.8, 2.1])
def test_scaled_fighter_keeps_its_proportions(height):
    rig = fighter_rig(height)
    assert rig.tails[:, 2].max() == pytest.approx(height)
    assert rig.heads[:, 2].min() == pytest.approx(0.0)
    arm = rig.lengths[[rig.index("upperarm_r"), rig.index("lowerarm_r")]].sum()
    assert 0.28 * height < arm < 0.36 * height


def test_hinge_bones_bend_toward_their_local_z():
    rig = fighter_rig()
    for name, bend in [("lowerarm_r", (0, -1, 0)), ("lowerarm_l", (0, -1, 0)), ("calf_l", (0, 1, 0))]:
        z = rig.rest_rotations[rig.index(name)][:, 2]
        assert np.dot(z, bend) > 0.99


def test_height_out_of_range_names_the_parameter():
    with pytest.raises(ValueError, match="height"):
        fighter_bones(0.3)

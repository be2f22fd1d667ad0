"""A humanoid rig as plain arrays: rest pose, hierarchy, role map, and forward kinematics.

The conventions follow Blender's armature space so that the Blender side converts nothing but
container types: a bone's rest matrix has its local +Y along head→tail, and a pose bone's local
rotation (the quaternion that gets keyed) is relative to its rest orientation, as in
``pose = parent_pose @ inv(parent_rest) @ rest @ basis``.
Quaternions are stored scalar-first (w, x, y, z), as Blender keys them.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from .geometry import cross, norm

# Roles the strike needs; a rig maps each to one of its bone names.
REQUIRED_ROLES: tuple[str, ...] = (
    "pelvis",
    "spine_01",
    "neck",
    "head",
    *(f"{part}_{side}" for side in ("l", "r") for part in ("clavicle", "upperarm", "lowerarm", "hand")),
    *(f"{part}_{side}" for side in ("l", "r") for part in ("thigh", "calf", "foot", "ball")),
)
# Roles a rig may lack: extra spine bones, a root bone at the feet, a weapon socket at the hand.
OPTIONAL_ROLES: tuple[str, ...] = ("root", "spine_02", "spine_03", "weapon_r", "weapon_l")
ALL_ROLES: tuple[str, ...] = REQUIRED_ROLES + OPTIONAL_ROLES

# role → the roles it hangs from, nearest first (the first one a rig maps is its parent), parents listed
# before children: the hierarchy a rig of the role bones alone takes (a Rigify-generated rig's ORG bones).
_TOP_SPINE = ("spine_03", "spine_02", "spine_01")
ROLE_PARENTS: dict[str, tuple[str, ...]] = {
    "root": (),
    "pelvis": ("root",),
    "spine_01": ("pelvis",),
    "spine_02": ("spine_01",),
    "spine_03": ("spine_02", "spine_01"),
    "neck": _TOP_SPINE,
    "head": ("neck",),
    **{
        role: parents
        for side in ("l", "r")
        for role, parents in (
            (f"clavicle_{side}", _TOP_SPINE),
            (f"upperarm_{side}", (f"clavicle_{side}",)),
            (f"lowerarm_{side}", (f"upperarm_{side}",)),
            (f"hand_{side}", (f"lowerarm_{side}",)),
            (f"weapon_{side}", (f"hand_{side}",)),
            (f"thigh_{side}", ("pelvis",)),
            (f"calf_{side}", (f"thigh_{side}",)),
            (f"foot_{side}", (f"calf_{side}",)),
            (f"ball_{side}", (f"foot_{side}",)),
        )
    },
}

T = TypeVar("T")
MIN_BONE_LENGTH = 1e-5  # metres; shorter bones have no defined direction


def _finite(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must be finite (no NaN or inf); allowed range: any finite number")


def normalized(
    v: np.ndarray, axis: int = -1, fallback: np.ndarray | Callable[[], np.ndarray] | None = None
) -> np.ndarray:
    """Unit vectors along ``axis``; zero vectors become ``fallback`` (default +Z) instead of NaN.

    A callable ``fallback`` is only evaluated when some vector needs it."""
    v = np.asarray(v, dtype=float)
    if v.shape[-1] == 3 and axis in (-1, v.ndim - 1):
        n = norm(v)[..., None]  # np.linalg.norm's bits, at a fraction of its cost
    else:
        n = np.linalg.norm(v, axis=axis, keepdims=True)
    safe = n > 1e-12
    if safe.all():
        return v / n  # nothing to fall back on: the same quotients as below
    out = np.where(safe, v / np.where(safe, n, 1.0), 0.0)
    if fallback is None:
        fallback = np.array([0.0, 0.0, 1.0])
    elif callable(fallback):
        fallback = fallback()
    return np.where(safe, out, np.broadcast_to(fallback, v.shape))


def rest_matrix_from_axes(head: np.ndarray, tail: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """Rest rotation (…, 3, 3) with +Y along head→tail and +Z toward ``z_hint`` (Blender's align_roll)."""
    y = normalized(np.asarray(tail, float) - np.asarray(head, float))
    hint = np.asarray(z_hint, dtype=float)
    z = hint - np.sum(hint * y, axis=-1, keepdims=True) * y
    z = normalized(z)
    x = cross(y, z)
    return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class Rig:
    """A rest pose in armature space (metres) with a role map.

    ``parents[i]`` is the index of bone i's parent, or -1; parents come before children.
    ``rest_rotations[i]`` is the bone's rest orientation (columns = local X, Y, Z in armature space).
    """

    names: tuple[str, ...]
    parents: np.ndarray  # (B,) int
    heads: np.ndarray  # (B, 3)
    tails: np.ndarray  # (B, 3)
    rest_rotations: np.ndarray  # (B, 3, 3)
    roles: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = tuple(self.names)
        object.__setattr__(self, "names", names)
        count = len(names)
        if count == 0:
            raise ValueError("rig.names must list at least one bone; allowed range: 1 or more bones")
        if len(set(names)) != count:
            raise ValueError("rig.names must be unique")
        parents = np.asarray(self.parents, dtype=int).reshape(-1)
        heads = np.asarray(self.heads, dtype=float).reshape(-1, 3)
        tails = np.asarray(self.tails, dtype=float).reshape(-1, 3)
        rest = np.asarray(self.rest_rotations, dtype=float).reshape(-1, 3, 3)
        for label, arr in (("rig.parents", parents), ("rig.heads", heads), ("rig.tails", tails)):
            if len(arr) != count:
                raise ValueError(f"{label} must have one entry per bone ({count})")
        if len(rest) != count:
            raise ValueError(f"rig.rest_rotations must have one entry per bone ({count})")
        for label, arr in (("rig.heads", heads), ("rig.tails", tails), ("rig.rest_rotations", rest)):
            _finite(label, arr)
        for i, p in enumerate(parents):
            if not -1 <= p < i:
                raise ValueError(
                    f"rig.parents[{i}] = {p}: a parent must come before its child; allowed range: -1 to {i - 1}"
                )
        lengths = np.linalg.norm(tails - heads, axis=1)
        short = np.flatnonzero(lengths < MIN_BONE_LENGTH)
        if short.size:
            raise ValueError(f"bone '{names[short[0]]}' has zero length; allowed range: length >= {MIN_BONE_LENGTH} m")
        ortho = np.abs(np.einsum("bji,bjk->bik", rest, rest) - np.eye(3)).max(axis=(1, 2))
        if np.any(ortho > 1e-4) or np.any(np.linalg.det(rest) < 0):
            bad = names[int(np.argmax(ortho))]
            raise ValueError(f"rig.rest_rotations of '{bad}' must be a rotation matrix (orthonormal, det +1)")
        roles = dict(self.roles)
        missing = [r for r in REQUIRED_ROLES if r not in roles]
        if missing:
            raise ValueError(f"rig.roles is missing {', '.join(missing)}; every required role must map to a bone")
        unknown = [r for r in roles if r not in ALL_ROLES]
        if unknown:
            raise ValueError(f"rig.roles has unknown roles {unknown}; allowed: {', '.join(ALL_ROLES)}")
        for role, bone in roles.items():
            if bone not in names:
                raise ValueError(f"rig.roles['{role}'] names bone '{bone}', which the rig does not have")
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "heads", heads)
        object.__setattr__(self, "tails", tails)
        object.__setattr__(self, "rest_rotations", rest)
        object.__setattr__(self, "roles", roles)

    @property
    def bone_count(self) -> int:
        return len(self.names)

    @property
    def lengths(self) -> np.ndarray:
        """Bone lengths (B,), head to tail (cached, read-only: the rig is frozen)."""
        cached = self.__dict__.get("_lengths")
        if cached is None:
            cached = np.linalg.norm(self.tails - self.heads, axis=1)
            cached.flags.writeable = False
            object.__setattr__(self, "_lengths", cached)
        return cached

    def index(self, role_or_name: str) -> int:
        """Bone index of a role (if mapped) or of a bone name."""
        name = self.roles.get(role_or_name, role_or_name)
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"the rig has no bone or role '{role_or_name}'") from None

    def has_role(self, role: str) -> bool:
        return role in self.roles

    def derived(self, key: Hashable, make: Callable[[], T]) -> T:
        """What ``make()`` derives from this rig's rest pose (a limb's measures, say), made once per ``key``:
        the rig is frozen, and a strike asks for the same ones many times."""
        cache = self.__dict__.setdefault("_derived", {})
        if key not in cache:
            cache[key] = make()
        return cache[key]

    def parent_relative_rest(self) -> tuple[np.ndarray, np.ndarray]:
        """Each bone's rest rotation and head offset relative to its parent's rest frame (cached, read-only)."""
        cached = self.__dict__.get("_parent_relative")
        if cached is not None:
            return cached
        rot = self.rest_rotations.copy()
        off = self.heads.copy()
        for i, p in enumerate(self.parents):
            if p >= 0:
                rot[i] = self.rest_rotations[p].T @ self.rest_rotations[i]
                off[i] = self.rest_rotations[p].T @ (self.heads[i] - self.heads[p])
        rot.flags.writeable = False
        off.flags.writeable = False
        object.__setattr__(self, "_parent_relative", (rot, off))  # the rig is frozen: computed once
        return rot, off


@dataclass(frozen=True)
class Pose:
    """Armature-space result of forward kinematics, per frame (leading dims) and bone."""

    rotations: np.ndarray  # (..., B, 3, 3)
    heads: np.ndarray  # (..., B, 3)
    tails: np.ndarray  # (..., B, 3)


def forward_kinematics(
    rig: Rig,
    local_quats: np.ndarray,
    local_locations: np.ndarray | None = None,
    *,
    base: Pose | None = None,
    bones: Sequence[int] | None = None,
) -> Pose:
    """Pose bones from local rotations (…, B, 4; w, x, y, z) and optional local locations (…, B, 3).

    Blender's rule: pose = parent_pose @ inv(parent_rest) @ rest @ basis, with the basis location
    expressed in the bone's rest frame. With ``base`` (a pose of the same frames) only ``bones`` (a
    :func:`subtree`) are posed anew and the others keep base's: each bone's arithmetic is its own, so
    where base came from the same keys this is the full pass's pose, bit for bit.
    """
    q = np.asarray(local_quats, dtype=float)
    if q.shape[-2:] != (rig.bone_count, 4):
        raise ValueError(f"local_quats must have shape (..., {rig.bone_count}, 4); got {q.shape}")
    lead = q.shape[:-2]
    loc = np.zeros((*lead, rig.bone_count, 3)) if local_locations is None else np.asarray(local_locations, float)
    rel_rot, rel_off = rig.parent_relative_rest()
    bones = list(range(rig.bone_count) if base is None else bones)
    if base is None:
        rots = np.empty((*lead, rig.bone_count, 3, 3))
        heads = np.empty((*lead, rig.bone_count, 3))
    else:
        rots, heads = base.rotations.copy(), base.heads.copy()
    basis = Rotation.from_quat(q[..., bones, :].reshape(-1, 4)[:, [1, 2, 3, 0]]).as_matrix()
    basis = basis.reshape(*lead, len(bones), 3, 3)
    for k, i in enumerate(bones):
        p = rig.parents[i]
        local_rest = rel_rot[i]
        offset = rel_off[i] + np.einsum("ij,...j->...i", local_rest, loc[..., i, :])
        if p < 0:
            rots[..., i, :, :] = local_rest @ basis[..., k, :, :]
            heads[..., i, :] = offset
        else:
            parent_rot = rots[..., p, :, :]
            rots[..., i, :, :] = parent_rot @ local_rest @ basis[..., k, :, :]
            heads[..., i, :] = heads[..., p, :] + np.einsum("...ij,...j->...i", parent_rot, offset)
    tails = heads + rots[..., :, :, 1] * rig.lengths[:, None]
    return Pose(rotations=rots, heads=heads, tails=tails)


def local_quats_from_world(
    rig: Rig, world_rotations: np.ndarray, *, base: np.ndarray | None = None, bones: Sequence[int] | None = None
) -> np.ndarray:
    """Invert forward kinematics for rotations: armature-space rotations (…, B, 3, 3) → local quats.

    With ``base`` (quats of the same frames) only ``bones`` (a :func:`subtree`) are converted anew."""
    world = np.asarray(world_rotations, dtype=float)
    rel_rot, _ = rig.parent_relative_rest()
    bones = list(range(rig.bone_count) if base is None else bones)
    lead = world.shape[:-3]
    basis = np.empty((*lead, len(bones), 3, 3))
    for k, i in enumerate(bones):
        p = rig.parents[i]
        parent = np.eye(3) if p < 0 else world[..., p, :, :]
        basis[..., k, :, :] = rel_rot[i].T @ np.swapaxes(parent, -1, -2) @ world[..., i, :, :]
    xyzw = Rotation.from_matrix(basis.reshape(-1, 3, 3)).as_quat()
    wxyz = xyzw[:, [3, 0, 1, 2]]
    wxyz = np.where(wxyz[:, :1] < 0, -wxyz, wxyz)  # one hemisphere, so keys interpolate the short way
    wxyz = wxyz.reshape(*lead, len(bones), 4)
    if base is None:
        return wxyz
    out = np.array(base, dtype=float)
    out[..., bones, :] = wxyz
    return out


def identity_quats(*lead: int, bones: int) -> np.ndarray:
    q = np.zeros((*lead, bones, 4))
    q[..., 0] = 1.0
    return q


def rig_from_arrays(
    names: Sequence[str],
    parents: Sequence[int],
    heads: np.ndarray,
    tails: np.ndarray,
    rest_rotations: np.ndarray,
    roles: Mapping[str, str],
) -> Rig:
    """Build a :class:`Rig`, reordering bones so that parents come first (Blender lists any order)."""
    names = list(names)
    parents = list(parents)
    order: list[int] = []
    placed: set[int] = set()
    while len(order) < len(names):
        progressed = False
        for i, p in enumerate(parents):
            if i not in placed and (p < 0 or p in placed):
                order.append(i)
                placed.add(i)
                progressed = True
        if not progressed:
            raise ValueError("rig.parents contains a cycle")
    new_index = {old: new for new, old in enumerate(order)}
    return Rig(
        names=tuple(names[i] for i in order),
        parents=np.array([new_index[parents[i]] if parents[i] >= 0 else -1 for i in order]),
        heads=np.asarray(heads, float)[order],
        tails=np.asarray(tails, float)[order],
        rest_rotations=np.asarray(rest_rotations, float)[order],
        roles=roles,
    )


def heads_from_world(
    rig: Rig, world_rotations: np.ndarray, located: Mapping[int, np.ndarray] | None = None
) -> np.ndarray:
    """Bone heads (…, B, 3) implied by world rotations (…, B, 3, 3); bones in ``located`` get the given heads.

    A bone without a location key sits where its parent's pose puts its rest offset, so only the
    located bones (root, pelvis) need heads; the rest follow, as Blender poses them.
    """
    world = np.asarray(world_rotations, dtype=float)
    located = {} if located is None else located
    _, rel_off = rig.parent_relative_rest()
    heads = np.empty((*world.shape[:-3], rig.bone_count, 3))
    for i, p in enumerate(rig.parents):
        if i in located:
            heads[..., i, :] = located[i]
        elif p < 0:
            heads[..., i, :] = rig.heads[i]
        else:
            heads[..., i, :] = heads[..., p, :] + np.einsum("...ij,j->...i", world[..., p, :, :], rel_off[i])
    return heads


def local_locations_from_world(rig: Rig, world_rotations: np.ndarray, world_heads: np.ndarray) -> np.ndarray:
    """Invert forward kinematics for locations: heads (…, B, 3) → basis locations in each bone's rest frame."""
    world = np.asarray(world_rotations, dtype=float)
    heads = np.asarray(world_heads, dtype=float)
    rel_rot, rel_off = rig.parent_relative_rest()
    loc = np.empty_like(heads)
    for i, p in enumerate(rig.parents):
        if p < 0:
            offset = heads[..., i, :]
        else:
            offset = np.einsum("...ji,...j->...i", world[..., p, :, :], heads[..., i, :] - heads[..., p, :])
        loc[..., i, :] = (offset - rel_off[i]) @ rel_rot[i]
    return loc


def continuous_hemisphere(quats: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip quaternion signs along ``axis`` (frames) so consecutive keys never jump hemispheres.

    The first key keeps w >= 0; each later key takes the sign that makes its dot with the previous one
    non-negative, so Blender's per-channel F-curve interpolation stays on the short arc.
    """
    q = np.moveaxis(np.asarray(quats, dtype=float), axis, 0)
    first = np.where(q[:1, ..., :1] < 0, -1.0, 1.0)
    dots = np.sum(q[1:] * q[:-1], axis=-1, keepdims=True)
    steps = np.where(dots < 0, -1.0, 1.0)
    signs = np.concatenate([first, first * np.cumprod(steps, axis=0)], axis=0)
    return np.moveaxis(q * signs, 0, axis)


def subtree(rig: Rig, bone: int) -> list[int]:
    """``bone`` and every bone below it, parents first: all that moves when ``bone`` turns."""
    bones = [bone]
    for i in range(bone + 1, rig.bone_count):  # parents come before children
        if rig.parents[i] in bones:
            bones.append(i)
    return bones


def is_ancestor(rig: Rig, ancestor: int, bone: int) -> bool:
    """Whether ``ancestor`` lies on the parent chain above ``bone``."""
    p = int(rig.parents[bone])
    while p >= 0:
        if p == ancestor:
            return True
        p = int(rig.parents[p])
    return False

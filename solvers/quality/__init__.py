"""Quality metrics for strikes: pose sanity (``pose``) and, when present, the chain's (``chain``)."""

from __future__ import annotations

import importlib
import importlib.util

from .pose import (
    BONE_LENGTH_TOLERANCE,
    ELBOW_RANGE,
    HAND_TARGET_TOLERANCE,
    HINGE_TOLERANCE,
    JERK_LIMIT,
    KNEE_RANGE,
    SHOULDER_CONE,
    HingeAngles,
    bone_length_error,
    elbow_angles,
    hand_target_error,
    hinge_angles,
    jerk,
    jerk_stats,
    joint_offset_error,
    knee_angles,
    pose_violations,
    shoulder_cone,
    spine_twist,
)

__all__ = [
    "BONE_LENGTH_TOLERANCE",
    "ELBOW_RANGE",
    "HAND_TARGET_TOLERANCE",
    "HINGE_TOLERANCE",
    "JERK_LIMIT",
    "KNEE_RANGE",
    "SHOULDER_CONE",
    "HingeAngles",
    "bone_length_error",
    "elbow_angles",
    "hand_target_error",
    "hinge_angles",
    "jerk",
    "jerk_stats",
    "joint_offset_error",
    "knee_angles",
    "pose_violations",
    "shoulder_cone",
    "spine_twist",
]

# The chain metrics live beside this file when that module is there; re-export its public names.
if importlib.util.find_spec(f"{__name__}.chain") is not None:
    _chain = importlib.import_module(f"{__name__}.chain")
    _names = getattr(_chain, "__all__", None) or [
        n
        for n, v in vars(_chain).items()
        if not n.startswith("_") and getattr(v, "__module__", None) == _chain.__name__
    ]
    for _n in _names:
        globals()[_n] = getattr(_chain, _n)
    __all__ += list(_names)

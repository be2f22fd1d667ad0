"""Quality metrics for strikes: pose sanity (``pose``), the chain's and the feet's when present, and the
motion-quality report that gathers them all (``report``)."""

from __future__ import annotations

import importlib
import importlib.util

from .kinematics import JERK_LIMIT, jerk, jerk_stats
from .pose import (
    BONE_LENGTH_TOLERANCE,
    ELBOW_RANGE,
    HAND_TARGET_TOLERANCE,
    HINGE_TOLERANCE,
    KNEE_RANGE,
    SHOULDER_CONE,
    HingeAngles,
    bone_length_error,
    elbow_angles,
    hand_target_error,
    hinge_angles,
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

# Other engineers' metrics live beside this file (the chain's, the feet's) when those modules are
# there; re-export their public names so ``solvers.quality`` is the one place to import metrics from.
for _module in ("chain", "feet"):
    if importlib.util.find_spec(f"{__name__}.{_module}") is None:
        continue
    _mod = importlib.import_module(f"{__name__}.{_module}")
    _names = getattr(_mod, "__all__", None) or [
        n for n, v in vars(_mod).items() if not n.startswith("_") and getattr(v, "__module__", None) == _mod.__name__
    ]
    _names = [n for n in _names if n not in __all__]  # pose's names win a clash (feet has its own knee_angles)
    for _n in _names:
        globals()[_n] = getattr(_mod, _n)
    __all__ += _names

# The report gathers all of the above; imported last, since it uses them. Its own names do not clash.
from .report import (  # noqa: E402
    METRICS,
    Metric,
    MetricSpec,
    MotionSample,
    MotionSeries,
    QualityReport,
    motion_report,
    motion_series,
    sample_from_armature,
    sample_from_strike,
    strike_report,
)

__all__ += [
    "METRICS",
    "Metric",
    "MetricSpec",
    "MotionSample",
    "MotionSeries",
    "QualityReport",
    "motion_report",
    "motion_series",
    "sample_from_armature",
    "sample_from_strike",
    "strike_report",
]

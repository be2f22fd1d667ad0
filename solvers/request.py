"""What a strike is asked for: the fighter, the weapon, the target, where the armature stands, the settings
and the footwork.

The first stage of the strike's pipeline (issue 17: a request → the body plan → the head and the hand →
the arms → the keys). :func:`solvers.strike.strike_planner` and
:func:`solvers.head_first.plan_head_first_strike` take a :class:`StrikeRequest`; it checks its fields once,
when it is made, so every stage after it may rely on them. What needs the rig posed in the world (upright,
a forward, the hierarchy the strike relies on) is checked where the solve frame is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .footwork_plan import Footwork
from .frame import decompose_world_matrix
from .params import StrikeParams, Target, Weapon
from .rig import Rig

__all__ = ["StrikeRequest", "check_request"]


@dataclass(frozen=True)
class StrikeRequest:
    """One strike's inputs, checked (ValueError naming the field) when it is made.

    ``rig`` is in armature space as Blender stores it, ``world_matrix`` (4, 4) the armature object's (a
    rotation, a uniform scale and a translation; kept as a read-only float copy), ``target`` in world.
    ``params`` None gives the defaults. ``footwork`` provides root motion and legs for the plan
    (see :class:`solvers.footwork_plan.FootworkRequest`); None: the feet stay planted.
    """

    rig: Rig
    weapon: Weapon
    target: Target
    world_matrix: np.ndarray
    params: StrikeParams = field(default_factory=StrikeParams)
    footwork: Footwork | None = None

    def __post_init__(self) -> None:
        if self.params is None:
            object.__setattr__(self, "params", StrikeParams())
        if not isinstance(self.rig, Rig):
            raise ValueError(f"rig must be a solvers.rig.Rig; got {type(self.rig).__name__}")
        if not isinstance(self.weapon, Weapon):
            raise ValueError(f"weapon must be a solvers.params.Weapon; got {type(self.weapon).__name__}")
        if not isinstance(self.target, Target):
            raise ValueError(f"target must be a solvers.params.Target; got {type(self.target).__name__}")
        if not isinstance(self.params, StrikeParams):
            raise ValueError(f"params must be a solvers.params.StrikeParams; got {type(self.params).__name__}")
        if self.footwork is not None and not callable(self.footwork):
            raise ValueError("footwork must be None or a callable taking a FootworkRequest")
        self.weapon.__post_init__()
        self.params.validate()
        decompose_world_matrix(self.world_matrix)
        world_matrix = np.array(self.world_matrix, dtype=float)
        world_matrix.flags.writeable = False
        object.__setattr__(self, "world_matrix", world_matrix)


def check_request(request: object) -> StrikeRequest:
    """``request`` itself, or ValueError if it is not a :class:`StrikeRequest`."""
    if not isinstance(request, StrikeRequest):
        raise ValueError(f"request must be a solvers.request.StrikeRequest; got {type(request).__name__}")
    return request

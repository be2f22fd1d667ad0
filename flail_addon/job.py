"""A bake that runs while the UI stays live, and stops on Esc leaving the scene untouched.

The scene is read on Blender's thread, the solver (pure numpy, no ``bpy``) runs on a worker thread, and
the keys are written back on Blender's thread once it is done: only the last step changes the scene, so
a cancelled or failed solve has changed nothing. The modal operator polls :meth:`BakeJob.poll` from a
timer; a test can drive the same object without any window.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from ..solvers.strike import Strike
from .bake import BakeResult, SolverInputs, prepare, solve, strike_start_frame, write_strike
from .scene_io import SceneError


class BakeCancelledError(Exception):
    """The user pressed Esc: the worker stops at the next candidate strike."""


@dataclass
class Outcome:
    """How a finished job ended: ``result`` when baked, else ``message`` (cancelled or an error)."""

    result: BakeResult | None = None
    message: str = ""
    cancelled: bool = False


class BakeJob:
    """One strike's solve on a worker thread; :meth:`poll` writes the keys when it is done."""

    def __init__(self, context, armature) -> None:
        self.armature_name = armature.name
        self.inputs: SolverInputs = prepare(context, armature)  # SceneError here: nothing started
        strike_start_frame(context.scene, armature.flail_strike)
        self.done = 0  # candidate strikes simulated so far, for the progress bar
        self._cancel = threading.Event()
        self._strike: Strike | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="flail-bake", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def _progress(self, done: int, most: int) -> None:
        self.done = done
        if self._cancel.is_set():
            raise BakeCancelledError

    def _run(self) -> None:
        try:
            self._strike = solve(self.inputs, progress=self._progress)
        except BaseException as error:  # handed to Blender's thread, which reports it
            self._error = error

    def poll(self, context) -> Outcome | None:
        """None while the solve runs; then the outcome, with the keys written if it was solved."""
        if self.running:
            return None
        if self._cancel.is_set() or isinstance(self._error, BakeCancelledError):
            return Outcome(message="Bake cancelled: nothing was changed", cancelled=True)
        if self._error is not None:
            raise self._error
        armature = context.scene.objects.get(self.armature_name)
        if armature is None:
            raise SceneError(f"'{self.armature_name}' left the scene while its strike was solved: nothing baked")
        inputs = self.inputs
        return Outcome(result=write_strike(context, armature, self._strike, inputs.weapon, inputs.params))

"""Solving while the UI stays live: a bake that Esc stops, and the live preview's re-plans.

The scene is read on Blender's thread, the solver (pure numpy, no ``bpy``) runs on a worker thread, and
keys are written back on Blender's thread once it is done: only the last step changes the scene, so a
cancelled or failed solve has changed nothing. The modal operator and the live preview poll from a
timer; a test can drive the same objects without any window.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from ..solvers.strike import Strike
from .bake import BakeResult, SolverInputs, fingerprint, prepare, solve, strike_start_frame, write_strike
from .scene_io import SceneError


class BakeCancelledError(Exception):
    """The user pressed Esc (or the preview's inputs changed): the worker stops at the next candidate."""


class SolveJob:
    """One strike's solve on a worker thread, from inputs already read off the scene."""

    def __init__(self, inputs: SolverInputs) -> None:
        self.inputs = inputs
        self.fingerprint = fingerprint(inputs)
        self.done = 0  # candidate strikes simulated so far, for the progress bar
        self._cancel = threading.Event()
        self._strike: Strike | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="flail-solve", daemon=True)

    def start(self) -> SolveJob:
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        """Cancel was asked for (its strike, if it got one, is not to be used)."""
        return self._cancel.is_set() or self.stopped_early

    @property
    def stopped_early(self) -> bool:
        """The solve itself was stopped by a cancel, before it had a strike."""
        return isinstance(self._error, BakeCancelledError)

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def strike(self) -> Strike:
        """The solved strike, once the job has stopped; re-raises the solver's error."""
        if self._error is not None:
            raise self._error
        return self._strike

    def _progress(self, done: int, most: int) -> None:
        self.done = done
        if self._cancel.is_set():
            raise BakeCancelledError

    def _run(self) -> None:
        try:
            self._strike = solve(self.inputs, progress=self._progress)
        except BaseException as error:  # handed to Blender's thread, which reports it
            self._error = error


@dataclass
class Outcome:
    """How a finished bake ended: ``result`` when baked, else ``message`` (cancelled)."""

    result: BakeResult | None = None
    message: str = ""
    cancelled: bool = False


class BakeJob:
    """One strike's bake: solved on a worker thread; :meth:`poll` writes the keys when it is done."""

    def __init__(self, context, armature) -> None:
        self.armature_name = armature.name
        inputs = prepare(context, armature)  # SceneError here: nothing started
        strike_start_frame(context.scene, armature.flail_strike)
        self._solve = SolveJob(inputs)

    def start(self) -> None:
        self._solve.start()

    def cancel(self) -> None:
        self._solve.cancel()

    @property
    def done(self) -> int:
        return self._solve.done

    @property
    def running(self) -> bool:
        return self._solve.running

    def wait(self, timeout: float | None = None) -> None:
        self._solve.wait(timeout)

    def poll(self, context) -> Outcome | None:
        """None while the solve runs; then the outcome, with the keys written if it was solved."""
        if self.running:
            return None
        if self._solve.cancelled:
            return Outcome(message="Bake cancelled: nothing was changed", cancelled=True)
        strike = self._solve.strike()
        armature = context.scene.objects.get(self.armature_name)
        if armature is None:
            raise SceneError(f"'{self.armature_name}' left the scene while its strike was solved: nothing baked")
        inputs = self._solve.inputs
        if fingerprint(prepare(context, armature)) != self._solve.fingerprint:
            raise SceneError(
                "The fighter, its target or a setting changed while the strike was solved: nothing baked. Bake again"
            )
        return Outcome(result=write_strike(context, armature, strike, inputs))

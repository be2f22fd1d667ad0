"""Live Preview: the strike re-planned as the user moves the target, the fighter or a setting, and drawn.

While the toggle (Window Manager, so never saved in the file) is on:
- any depsgraph update notes a change; once changes have settled for ``DEBOUNCE_S``, a timer reads the
  active fighter's inputs, and if their fingerprint differs from the plan's, re-plans on a worker thread
  (``job.SolveJob``, cancelling a stale one). The viewport never waits on the solver.
- a draw handler draws the planned hand and head paths, the impact point, and the decision and zone,
  in the colours Blender's motion paths use (before / after the current frame).
- Bake Strike takes the previewed plan when the inputs still match it (``plan_for``), so it writes
  exactly what was shown, without solving again.
Turning it off cancels the worker and removes every handler, timer and drawn batch.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import blf
import bpy
import gpu
from gpu_extras.batch import batch_for_shader

from ..solvers.scene.plan_view import PlanView, plan_view
from ..solvers.strike import Strike
from .bake import SolverInputs, fingerprint, prepare
from .job import SolveJob
from .ownership import active_armature
from .scene_io import SceneError

DEBOUNCE_S = 0.25  # s the inputs must rest before a re-plan: a drag of the target re-plans once, at its end
TICK_S = 0.1  # s between the timer's looks at the worker: the plan appears within a tenth of a second
HEAD_LINE_WIDTH = 3.0  # px: the head's path, what must hit, reads first
HAND_LINE_WIDTH = 1.5  # px
IMPACT_POINT_SIZE = 10.0  # px
# Blender 5.0's default motion-path colours, for 4.2, whose theme does not have them.
BEFORE_FRAME = (0.949, 0.180, 0.137)
AFTER_FRAME = (0.471, 0.949, 0.267)


@dataclass
class Preview:
    """One fighter's preview: when its inputs last changed, the re-plan in flight, and the plan shown."""

    armature_name: str
    changed_at: float | None = 0.0  # monotonic seconds of the last change not yet looked at
    job: SolveJob | None = None  # a re-plan in flight
    shown: SolveJob | None = None  # the finished re-plan whose strike is drawn
    message: str = ""  # why there is no plan (the inputs' error), for the panel

    def note_change(self, now: float) -> None:
        self.changed_at = now

    def tick(self, context, now: float) -> bool:
        """Take a finished re-plan, and start one once the inputs have settled and differ from the plan's.
        Returns whether the drawing changed."""
        redraw = self._take_finished()
        if self.changed_at is None or now - self.changed_at < DEBOUNCE_S:
            return redraw
        self.changed_at = None
        armature = context.scene.objects.get(self.armature_name)
        if armature is None:
            return redraw
        try:
            inputs = prepare(context, armature)
        except SceneError as error:  # nothing to plan until the user fixes it; a re-plan in flight is stale
            if self.job is not None:
                self.job.cancel()
            self.job, self.shown, self.message = None, None, str(error)
            return True
        digest = fingerprint(inputs)
        latest = self.job or self.shown
        if latest is None or latest.fingerprint != digest:
            if self.job is not None:
                self.job.cancel()  # planned from inputs that are gone
            self.job = SolveJob(inputs).start()
        return redraw

    def _take_finished(self) -> bool:
        job = self.job
        if job is None or job.running:
            return False
        self.job = None
        if job.cancelled:
            return False
        try:
            job.strike()
        except Exception as error:  # the solver's refusal, shown in the panel instead of a plan
            self.message, self.shown = str(error), None
            return True
        self.message, self.shown = "", job
        return True

    def plan_for(self, inputs: SolverInputs) -> Strike | None:
        """The previewed strike if it was planned from exactly ``inputs``, else None."""
        if self.shown is None or self.shown.fingerprint != fingerprint(inputs):
            return None
        return self.shown.strike()

    def stop(self) -> None:
        if self.job is not None:
            self.job.cancel()
        self.job = self.shown = None


@dataclass
class _State:
    """What is registered while the preview is on: one home, so turning it off removes all of it."""

    preview: Preview | None = None
    draw_handles: list = field(default_factory=list)


_state = _State()


def active_preview() -> Preview | None:
    return _state.preview


def is_running() -> bool:
    """Whether any part of the preview is registered (a test checks that off means all gone)."""
    return bool(
        _state.preview is not None
        or _state.draw_handles
        or _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post
        or bpy.app.timers.is_registered(_tick)
    )


def start(context) -> None:
    """Preview the active armature's strike until :func:`stop`."""
    stop()
    armature = active_armature(context)
    if armature is None:
        raise SceneError("Select an armature (the fighter) to preview its strike")
    _state.preview = Preview(armature.name, changed_at=time.monotonic() - DEBOUNCE_S)
    bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph_update)
    bpy.app.timers.register(_tick, first_interval=TICK_S)
    space = bpy.types.SpaceView3D
    _state.draw_handles = [
        (space, space.draw_handler_add(_draw_paths, (), "WINDOW", "POST_VIEW")),
        (space, space.draw_handler_add(_draw_label, (), "WINDOW", "POST_PIXEL")),
    ]


def planned_strike(inputs: SolverInputs) -> Strike | None:
    """The previewed strike if the preview planned exactly ``inputs`` (for Bake Strike), else None."""
    return _state.preview.plan_for(inputs) if _state.preview is not None else None


def stop() -> None:
    """Cancel the re-plan and remove every handler, timer and drawn batch."""
    if _state.preview is not None:
        _state.preview.stop()
    _state.preview = None
    for space, handle in _state.draw_handles:
        space.draw_handler_remove(handle, "WINDOW")
    _state.draw_handles = []
    while _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    _tag_redraw()


def _on_depsgraph_update(scene, depsgraph) -> None:
    if _state.preview is not None:
        _state.preview.note_change(time.monotonic())


@bpy.app.handlers.persistent
def _on_load(*args) -> None:
    """A new file: the preview belonged to the old one (registered with the add-on, not the preview)."""
    stop()


def _tick() -> float | None:
    preview = _state.preview
    if preview is None:
        return None
    try:
        changed = preview.tick(bpy.context, time.monotonic())
    except Exception as error:  # a bug of ours: keep the timer, say it in the panel and the viewport
        preview.message, preview.shown = f"{type(error).__name__}: {error}", None
        changed = True
    if changed:
        _tag_redraw()
    return TICK_S


def _tag_redraw() -> None:
    for window in getattr(bpy.context.window_manager, "windows", []):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def current_view(context) -> PlanView | None:
    """The shown plan as lines and points at the scene's current frame, or None."""
    preview = _state.preview
    if preview is None or preview.shown is None:
        return None
    armature = context.scene.objects.get(preview.armature_name)
    settings = armature.flail_strike if armature is not None else None
    start_frame = settings.start_frame if settings is not None and not settings.use_current_frame else None
    scene_frame = context.scene.frame_current
    offset = 0 if start_frame is None else scene_frame - start_frame
    return plan_view(preview.shown.strike(), offset)


def path_colours() -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Before and after the current frame, as the user's theme draws motion paths; the impact, as a
    selected vertex."""
    theme = bpy.context.preferences.themes[0].view_3d
    before = tuple(getattr(theme, "before_current_frame", BEFORE_FRAME))
    after = tuple(getattr(theme, "after_current_frame", AFTER_FRAME))
    return before, after, tuple(theme.vertex_select)


def _draw_paths() -> None:
    view = current_view(bpy.context)
    if view is None:
        return
    before, after, impact = path_colours()
    line = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    line.uniform_float("viewportSize", gpu.state.viewport_get()[2:])
    gpu.state.blend_set("ALPHA")
    for points, colour, width in (
        (view.hand_before, before, HAND_LINE_WIDTH),
        (view.hand_after, after, HAND_LINE_WIDTH),
        (view.head_before, before, HEAD_LINE_WIDTH),
        (view.head_after, after, HEAD_LINE_WIDTH),
    ):
        if len(points) >= 2:
            line.uniform_float("lineWidth", width)
            line.uniform_float("color", (*colour, 1.0))
            batch_for_shader(line, "LINE_STRIP", {"pos": points.tolist()}).draw(line)
    point = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    gpu.state.point_size_set(IMPACT_POINT_SIZE)
    point.uniform_float("color", (*impact, 1.0))
    batch_for_shader(point, "POINTS", {"pos": [view.impact.tolist()]}).draw(point)
    gpu.state.blend_set("NONE")


def _draw_label() -> None:
    preview = _state.preview
    if preview is None:
        return
    view = current_view(bpy.context)
    text = f"Flail preview: {view.label}" if view is not None else f"Flail preview: {preview.message or 'planning…'}"
    blf.position(0, 20, 40, 0)
    blf.size(0, 14)
    blf.draw(0, text)


def _is_on(window_manager) -> bool:
    """The toggle shows whether the preview runs: it stores nothing, so no file or reload can disagree."""
    return _state.preview is not None


def _turn(window_manager, on: bool) -> None:
    if not on:
        stop()
        return
    try:
        start(bpy.context)
    except SceneError:  # no armature active: the toggle stays off
        stop()


def register() -> None:
    bpy.app.handlers.load_pre.append(_on_load)
    bpy.types.WindowManager.flail_live_preview = bpy.props.BoolProperty(
        name="Live Preview",
        get=_is_on,
        set=_turn,
        description="Re-plan the strike in the background while you move the target, the fighter or a "
        "setting, and draw its hand and head paths in the viewport",
    )


def unregister() -> None:
    stop()
    while _on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_on_load)
    del bpy.types.WindowManager.flail_live_preview

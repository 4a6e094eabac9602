"""The synthesis backend of the viewer: adapts :class:`ssomotion.synthesis.rollout.Rollout`
events to the viewer's rollout protocol (:mod:`viewer.protocol`).

Heavy work (loading the model, preparing the scene's SDF and navigation) happens lazily on
the first ``next()``, i.e. in the viewer's worker thread.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from ssomotion.conventions import DEFAULT_STEPS, FPS
from viewer import protocol as vs

class SynthesisBackend:
    """``backend(request) -> events`` over a :class:`~ssomotion.synthesis.api.Synthesizer`."""

    name = "ssomotion synthesis"

    def __init__(self, checkpoint: Path, steps: int = DEFAULT_STEPS):
        self.checkpoint = Path(checkpoint)
        self.steps = steps
        self._synth = None
        self._contexts: dict[int, object] = {}

    def __call__(self, request: vs.RolloutRequest) -> Iterator[vs.RolloutEvent]:
        return self._events(request)

    # ------------------------------------------------------------------ helpers
    def _synthesizer(self):
        if self._synth is None:
            from ssomotion.synthesis.api import Synthesizer

            self._synth = Synthesizer(self.checkpoint)
        return self._synth

    def _context(self, request: vs.RolloutRequest):
        from ssomotion.synthesis.api import scene_context

        key = id(request.occupancy)
        if key not in self._contexts:
            self._contexts = {key: scene_context(request.scene, request.occupancy, self._synthesizer().body)}
        return self._contexts[key]

    def _events(self, request: vs.RolloutRequest) -> Iterator[vs.RolloutEvent]:
        from ssomotion.synthesis import rollout as ro

        synth = self._synthesizer()
        ctx = self._context(request)
        text = instruction_of(request)
        start = (request.start.x, request.start.y, request.start.heading_deg)
        cfg = ro.RolloutConfig(steps=self.steps, seed=request.seed)
        rollout, plan = synth.rollout(ctx, text, start, cfg)
        for task in plan:
            if task.path is not None:
                pts = np.asarray(task.path.waypoints, np.float64)
                yield vs.PathPlanned(np.column_stack([pts, np.full(len(pts), ctx.floor_z + 0.02)]))
        sent = 0
        for ev in rollout:
            if isinstance(ev, ro.RoundStarted):
                yield vs.RoundStarted(ev.round, sent, ev.maps, ev.task_index)
            elif isinstance(ev, ro.DenoiseStepEvent):
                yield vs.DenoisingStep(ev.round, ev.step, ev.num_steps, ev.x_t[0], ev.x0[0])
            elif isinstance(ev, ro.RoundDone):
                params = ev.params[0]
                yield vs.RoundDone(ev.round, params[sent:], None, float(FPS), cfg.round_frames, cfg.history)
                sent = len(params)
            elif isinstance(ev, ro.TaskSwitched) and ev.sample == 0 and ev.next_index is not None:
                nxt = plan[ev.next_index]
                yield vs.TaskSwitched(ev.next_index, nxt.action, nxt.task.text, nxt.object_instance or -1)
            elif isinstance(ev, ro.Finished):
                yield vs.Finished(None, ev.result.params[0], None, float(ev.result.fps))


def instruction_of(request: vs.RolloutRequest) -> str:
    """The text to plan: the typed instruction, else the clicked task, else the walk goal."""
    if request.instruction.strip():
        return request.instruction.strip()
    if request.task is not None:
        if request.task.instance >= 0:
            return f"{request.task.action} on #{request.task.instance}" if request.task.action != "walk" else f"walk to #{request.task.instance}"
        x, y, _ = request.task.point
        return f"walk to {x:.2f} {y:.2f}"
    if request.goal is not None:
        return f"walk to {request.goal[0]:.2f} {request.goal[1]:.2f}"
    from ssomotion.errors import SSOMotionError

    raise SSOMotionError("nothing to synthesise: click a goal, pick a piece of furniture or type an instruction")

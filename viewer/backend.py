"""The synthesis backend of the viewer: starts a library rollout for a viewer
:class:`~viewer.protocol.RolloutRequest` (the scene prepared once per occupancy, the
instruction and start taken from the request) and hands back the library's own event stream,
:meth:`ssomotion.synthesis.api.Synthesizer.events`, untranslated.

Heavy work (loading the model, preparing the scene's SDF and navigation, planning) happens
lazily on the first ``next()``, i.e. in the viewer's worker thread.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

from ssomotion.conventions import DEFAULT_STEPS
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
        from ssomotion.synthesis.rollout import RolloutConfig

        synth = self._synthesizer()
        ctx = self._context(request)
        start = (request.start.x, request.start.y, request.start.heading_deg)
        yield from synth.events(ctx, instruction_of(request), start, RolloutConfig(steps=self.steps, seed=request.seed))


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

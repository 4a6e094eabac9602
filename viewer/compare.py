"""A/B comparison: a second motion (slot B) shown in the same scene as a translucent ghost.

:class:`Comparison` holds slot B (GUI-free): its motion, its per-frame penetration (the same
:meth:`Session.compute_penetration_profile`, i.e. :mod:`ssomotion.penetration`, as the first
motion's) and a label. B is frame-synced to the session: it shows frame
:meth:`Comparison.frame_index` (the session's frame, held at B's last frame when B is
shorter), so the timeline plays both. It fills from a file (:func:`prepare_second`) or from
a new rollout of the session's current request with another seed (:func:`synthesize_second`),
both worker-safe. :class:`GhostBody` draws it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyvista as pv

from ssomotion.conventions import FPS, MOTION_DIM
from ssomotion.penetration import PenetrationProfile
from ssomotion.synthesis.events import DenoiseStepEvent, Finished, RoundDone
from viewer.motion import MotionTrack
from ssomotion.render.scene_mesh import faces_cells
from viewer.renderables import Renderable, _write_points, vertex_normals
from viewer.session import Cancelled, Change, Session, prepare_motion

#: The ghost body's colour (RGB 0..255) and opacity.
GHOST_RGB = (40, 170, 230)
GHOST_OPACITY = 0.4


@dataclass(frozen=True, eq=False)
class SecondMotion:
    """What fills slot B: ``motion``, its ``profile`` (None without a penetration measure)
    and a short ``label`` (the file name, or ``seed 3``)."""

    motion: MotionTrack
    profile: PenetrationProfile | None
    label: str


def prepare_second(session: Session, path: str | Path, cancelled: Callable[[], bool] | None = None) -> SecondMotion:
    """Read motion file ``path`` and measure its penetration in the session's scene (worker-safe)."""
    motion = prepare_motion(path, session.body)
    return SecondMotion(motion, session.compute_penetration_profile(motion, cancelled), Path(path).name)


def synthesize_second(session: Session, seed: int, progress: Callable[[float, str], None],
                      cancelled: Callable[[], bool]) -> SecondMotion:
    """Roll out the session's current request (start, goal, task, instruction) with ``seed``
    to the end, without touching the session's own rollout or motion (worker-safe; raises
    :class:`Cancelled`). The motion is sample 0's final one (``Finished``), else its motion
    after the last round."""
    events = iter(session.rollout_backend(session.rollout_request(seed)))
    so_far: np.ndarray | None = None
    final, fps, rounds = None, float(FPS), {}
    for ev in events:
        if cancelled():
            close = getattr(events, "close", None)
            if close is not None:
                close()
            raise Cancelled()
        if isinstance(ev, DenoiseStepEvent):
            progress((ev.step + 1) / max(ev.num_steps, 1), f"seed {seed}: round {ev.round + 1}, step {ev.step + 1}/{ev.num_steps}")
        elif isinstance(ev, RoundDone):
            so_far = np.asarray(ev.params[0], np.float32).reshape(-1, MOTION_DIM)
            rounds = {"round_frames": ev.round_frames, "history": ev.history}
        elif isinstance(ev, Finished):
            final, fps = ev.result.sample(0), float(ev.result.fps)
            break
    params = np.asarray(final, np.float32) if final is not None else so_far
    if params is None or len(params) == 0:
        from ssomotion.errors import SSOMotionError

        raise SSOMotionError(f"seed {seed}: the rollout made no frames")
    motion = MotionTrack(params, np.asarray(session.body.joints(params), np.float32), fps, **rounds)
    return SecondMotion(motion, session.compute_penetration_profile(motion, cancelled), f"seed {seed}")


class Comparison:
    """Slot B of an A/B comparison over ``session`` (see the module docstring)."""

    def __init__(self, session: Session):
        self.session = session
        self.second: SecondMotion | None = None
        #: the seed "Synthesize again with another seed" uses next (the first motion's is 0)
        self.next_seed = 1
        self._pose_cache: tuple[tuple, tuple[np.ndarray, np.ndarray]] | None = None

    @property
    def motion(self) -> MotionTrack | None:
        return self.second.motion if self.second is not None else None

    @property
    def profile(self) -> PenetrationProfile | None:
        return self.second.profile if self.second is not None else None

    @property
    def label(self) -> str:
        return self.second.label if self.second is not None else ""

    def apply(self, second: SecondMotion | None) -> None:
        """Fill slot B (None empties it)."""
        self.second, self._pose_cache = second, None
        s = self.session
        if second is None:
            s.info("second motion cleared")
        else:
            m = second.motion
            longer = f"; its last {len(m) - s.num_frames} frames lie past the first motion's end" \
                if s.motion is not None and len(m) > s.num_frames else ""
            s.info(f"second motion (B, ghost) {second.label}: {len(m)} frames{longer}")
        s.notify(Change.COMPARE)

    def clear(self) -> None:
        self.apply(None)

    def frame_index(self) -> int | None:
        """B's frame shown with the session's: the same index, held at B's last frame (None: no B)."""
        m = self.motion
        if m is None:
            return None
        s = self.session
        i = s.frame_index if s.showing == "motion" and s.motion is not None else 0
        return int(min(max(i, 0), len(m) - 1))

    def pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(vertices (V, 3), joints (22, 3))`` of B's body now (cached per frame), or None."""
        i = self.frame_index()
        if i is None:
            return None
        body = self.session.body
        key = (id(self.second), i, id(body))
        if self._pose_cache is None or self._pose_cache[0] != key:
            verts, joints = body.pose(self.motion.params[i][None])
            self._pose_cache = (key, (np.asarray(verts[0], np.float32), np.asarray(joints[0], np.float32)))
        return self._pose_cache[1]


class GhostBody(Renderable):
    """Slot B's body: one translucent mesh in :data:`GHOST_RGB`, updated in place per frame."""

    layer = "body"

    def __init__(self, comparison: Comparison):
        super().__init__()
        self.comparison = comparison
        self._mesh: pv.PolyData | None = None

    @property
    def vertices(self) -> np.ndarray | None:
        """``(V, 3)`` the ghost's vertices drawn now (None: not drawn)."""
        a = self.actors.get("ghost")
        return None if a is None or not a.GetVisibility() else np.array(self._mesh.points)

    def sync(self, plotter, session, changes):
        if changes & {Change.FRAME, Change.MOTION, Change.COMPARE, Change.SCENE, Change.START}:
            posed = self.comparison.pose() if session.prepared is not None else None
            if posed is None:
                self._remove(plotter)
                self._mesh = None
            else:
                verts, _ = posed
                faces = session.body.faces
                if self._mesh is None or self._mesh.n_points != len(verts):
                    self._remove(plotter)
                    self._mesh = pv.PolyData(verts.copy(), faces_cells(faces))
                    self._mesh.point_data["Normals"] = vertex_normals(verts, faces)
                    self._mesh.point_data.active_normals_name = "Normals"
                    self.actors["ghost"] = plotter.add_mesh(self._mesh, color=GHOST_RGB, opacity=GHOST_OPACITY,
                                                            name="ghost_body", reset_camera=False, render=False,
                                                            pickable=False)
                    self.actors["ghost"].prop.interpolation = "gouraud"
                else:
                    _write_points(self._mesh, verts)
                    self._mesh.point_data["Normals"][:] = vertex_normals(verts, faces)
                    self._mesh.GetPointData().GetArray("Normals").Modified()
        self._show(self.visible(session))

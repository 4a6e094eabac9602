"""The :class:`Motion` value type: a clip of SMPL-X body parameters in the Z-up world.

Each frame is 69 numbers (the official SSOMotion layout): global orient axis-angle (3),
21 body-joint axis-angle rotations (63), translation (3). Parameters live directly in the
project's Z-up world (see :mod:`ssomotion.body.model`): an upright body facing +y has
``global_orient`` = :data:`~ssomotion.body.rotations.Y_UP_TO_Z_UP_FACING_Y`.

Rigid moves of a clip (:meth:`Motion.transformed`, :meth:`Motion.canonicalize`) rotate the
body about its pelvis joint, not the origin, so the translation is corrected with the rest
pelvis ``J0`` of the body model: for a world move ``x -> R x + t``,
``orient' = R orient`` and ``transl' = R (J0 + transl) + t - J0``.

Files: :mod:`ssomotion.body.motion_file` reads and writes clips (``write_motion_file``,
``read_motion_file``), the one motion file format.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch

from ssomotion.body import skeleton as sk
from ssomotion.body.actions import ACTIONS
from ssomotion.body.rotations import (
    axis_angle_to_6d,
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    sixd_to_axis_angle,
    slerp_axis_angle,
)
from ssomotion.conventions import BODY_POSE, FPS, MOTION_DIM, ORIENT, POSE_DIM, TRANSL
from ssomotion.errors import ValueRangeError

#: World reflection used by :meth:`Motion.mirror`: across the plane x = 0.
MIRROR_WORLD = np.diag([-1.0, 1.0, 1.0])


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion clip.

    Attributes:
        params: (T, 69) float32: orient (3), body pose (63), translation (3) per frame.
        fps: frames per second.
        actions: one label per frame, from :data:`ACTIONS` or "" (unlabelled); empty
            means all unlabelled.
        source: where the clip came from (file, dataset, generator), free text.
        betas: optional (num_betas,) body shape; None = the model's mean shape.
    """

    params: np.ndarray
    fps: float = float(FPS)
    actions: tuple[str, ...] = ()
    source: str = ""
    betas: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        params = np.asarray(self.params, dtype=np.float32)
        if params.ndim != 2 or params.shape[1] != MOTION_DIM:
            raise ValueRangeError(f"motion params must be (T, 69), got {params.shape}")
        if not np.all(np.isfinite(params)):
            raise ValueRangeError("motion params contain NaN or infinity")
        if not self.fps > 0:
            raise ValueRangeError(f"fps must be positive, got {self.fps}")
        actions = tuple(self.actions) or ("",) * len(params)
        if len(actions) != len(params):
            raise ValueRangeError(f"{len(actions)} action labels for {len(params)} frames")
        bad = sorted({a for a in actions if a and a not in ACTIONS})
        if bad:
            raise ValueRangeError(f"unknown action label(s) {bad}; expected {', '.join(ACTIONS)}")
        object.__setattr__(self, "params", _frozen(params))
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "actions", actions)
        if self.betas is not None:
            object.__setattr__(self, "betas", _frozen(np.asarray(self.betas, dtype=np.float32).reshape(-1)))

    # ------------------------------------------------------------------ views

    def __len__(self) -> int:
        return len(self.params)

    @property
    def num_frames(self) -> int:
        return len(self.params)

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (len(self) - 1) / self.fps

    @property
    def global_orient(self) -> np.ndarray:
        return self.params[:, ORIENT]

    @property
    def body_pose(self) -> np.ndarray:
        return self.params[:, BODY_POSE]

    @property
    def transl(self) -> np.ndarray:
        return self.params[:, TRANSL]

    def replace(self, **changes) -> "Motion":
        """A copy with some fields changed."""
        fields = dict(params=self.params, fps=self.fps, actions=self.actions, source=self.source, betas=self.betas)
        fields.update(changes)
        return Motion(**fields)

    # ------------------------------------------------------------------ rotations

    def axis_angles(self) -> np.ndarray:
        """(T, 22, 3) orient then the 21 body joints."""
        return self.params[:, :POSE_DIM].reshape(-1, sk.NUM_BODY_JOINTS, 3)

    def rotation_matrices(self) -> np.ndarray:
        """(T, 22, 3, 3)."""
        return axis_angle_to_matrix(torch.tensor(self.axis_angles(), dtype=torch.float64)).numpy()

    def to_6d(self) -> np.ndarray:
        """(T, 22 * 6 + 3): 6D rotations of the 22 joints, then the translation."""
        sixd = axis_angle_to_6d(torch.tensor(self.axis_angles(), dtype=torch.float64)).numpy()
        return np.concatenate([sixd.reshape(len(self), -1), self.transl], axis=1).astype(np.float32)

    @classmethod
    def from_6d(cls, array: np.ndarray, **fields) -> "Motion":
        """Inverse of :meth:`to_6d` (the 6D halves are Gram-Schmidt orthonormalised)."""
        array = np.asarray(array, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] != sk.NUM_BODY_JOINTS * 6 + 3:
            raise ValueRangeError(f"6D motion must be (T, {sk.NUM_BODY_JOINTS * 6 + 3}), got {array.shape}")
        sixd = torch.as_tensor(array[:, :-3].reshape(len(array), sk.NUM_BODY_JOINTS, 6))
        rotvec = sixd_to_axis_angle(sixd).numpy().reshape(len(array), -1)
        return cls(np.concatenate([rotvec, array[:, -3:]], axis=1), **fields)

    # ------------------------------------------------------------------ bodies

    def _model(self, body_model):
        if body_model is None:
            from ssomotion.body.model import default_body_model

            return default_body_model()
        return body_model

    def joints(self, body_model=None) -> np.ndarray:
        """(T, 22, 3) world positions of the body joints (forward kinematics)."""
        model = self._model(body_model)
        with torch.no_grad():
            return model.joints(torch.tensor(self.params), betas=self.betas).cpu().numpy()

    def vertices(self, body_model=None, chunk: int = 128) -> np.ndarray:
        """(T, V, 3) world positions of the mesh vertices."""
        model = self._model(body_model)
        out = []
        with torch.no_grad():
            for start in range(0, len(self), chunk):
                out.append(model(torch.tensor(self.params[start : start + chunk]), betas=self.betas).vertices.cpu().numpy())
        return np.concatenate(out) if out else np.zeros((0, model.num_vertices, 3), np.float32)

    def _rest_pelvis(self, body_model) -> np.ndarray:
        model = self._model(body_model)
        betas = None if self.betas is None else torch.tensor(self.betas)[None]
        with torch.no_grad():
            return model.rest_pelvis(betas).reshape(3).cpu().double().numpy()

    # ------------------------------------------------------------------ rigid moves

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, body_model=None) -> "Motion":
        """The clip moved rigidly in the world by ``x -> rotation @ x + translation``
        (every joint and vertex moves so, exactly)."""
        r = np.asarray(rotation, dtype=np.float64)
        t = np.asarray(translation, dtype=np.float64).reshape(3)
        j0 = self._rest_pelvis(body_model)
        orient = axis_angle_to_matrix(torch.tensor(self.global_orient, dtype=torch.float64))
        new_orient = matrix_to_axis_angle(torch.as_tensor(r) @ orient).numpy()
        new_transl = (j0 + self.transl.astype(np.float64)) @ r.T + t - j0
        return self.replace(params=np.concatenate([new_orient, self.body_pose, new_transl], axis=1))

    def canonical_transform(self, body_model=None, frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), t (3,)) that moves frame ``frame`` into the body frame: pelvis to the
        origin in xy (height kept), x = right hip - left hip made horizontal, z up, y = z x x
        (forward)."""
        j = self.replace(params=self.params[frame : frame + 1], actions=()).joints(body_model)[0].astype(np.float64)
        return body_frame(j)

    def canonicalize(self, body_model=None) -> "Motion":
        """The clip moved so its first frame is in the body frame (facing +y, pelvis above
        the origin)."""
        r, t = self.canonical_transform(body_model)
        return self.transformed(r, t, body_model)

    def mirror(self, body_model=None) -> "Motion":
        """Left/right mirror image of the clip across the world plane x = 0 (for a
        canonicalised clip: the body's own sagittal plane at its first frame).

        Each rotation ``R`` becomes ``S R S`` with ``S = diag(-1, 1, 1)`` (the world's and
        SMPL-X's lateral axis are both x), i.e. axis-angle ``(x, y, z) -> (x, -y, -z)``,
        and left and right joints swap; ``transl' = S (J0 + transl) - J0``. Exact for a
        left/right symmetric template (the mannequin); real SMPL-X templates are symmetric
        to a few millimetres. An involution: ``m.mirror().mirror() == m``.
        """
        aa = self.axis_angles().astype(np.float64) * np.array([1.0, -1.0, -1.0])
        aa = np.concatenate([aa[:, :1], aa[:, 1:][:, sk.BODY_MIRROR_INDEX[1:] - 1]], axis=1)
        j0 = self._rest_pelvis(body_model)
        transl = (j0 + self.transl.astype(np.float64)) @ MIRROR_WORLD.T - j0
        return self.replace(params=np.concatenate([aa.reshape(len(self), -1), transl], axis=1))

    # ------------------------------------------------------------------ time

    def slice(self, start: int, stop: int | None = None) -> "Motion":
        """Frames ``start:stop`` (Python slice semantics)."""
        sl = slice(start, stop)
        return self.replace(params=self.params[sl], actions=self.actions[sl])

    @staticmethod
    def concat(motions: Sequence["Motion"]) -> "Motion":
        """Clips one after another (same fps and shape)."""
        motions = list(motions)
        if not motions:
            raise ValueRangeError("nothing to concatenate")
        first = motions[0]
        for m in motions[1:]:
            if m.fps != first.fps:
                raise ValueRangeError(f"cannot concatenate clips at {first.fps} and {m.fps} fps; resample first")
            if (m.betas is None) != (first.betas is None) or (m.betas is not None and not np.array_equal(m.betas, first.betas)):
                raise ValueRangeError("cannot concatenate clips of different body shapes")
        sources = list(dict.fromkeys(m.source for m in motions if m.source))
        return first.replace(
            params=np.concatenate([m.params for m in motions]),
            actions=tuple(a for m in motions for a in m.actions),
            source=" + ".join(sources),
        )

    def resample(self, fps: float) -> "Motion":
        """The clip at ``fps``: slerp for rotations (roma), linear for the translation,
        nearest frame for the action labels. The first and last frames are kept exactly;
        the frame count is ``round(duration * fps) + 1`` (so the duration is rounded to
        whole frames of the new rate)."""
        if not fps > 0:
            raise ValueRangeError(f"fps must be positive, got {fps}")
        n_old = len(self)
        n_new = int(round((n_old - 1) * fps / self.fps)) + 1 if n_old > 1 else n_old
        src = np.linspace(0.0, n_old - 1, n_new) if n_new > 1 else np.zeros(n_new)
        i0 = np.clip(np.floor(src).astype(np.int64), 0, max(n_old - 2, 0))
        i1 = np.minimum(i0 + 1, n_old - 1)
        w = src - i0
        p = torch.tensor(self.params, dtype=torch.float64)
        aa = p[:, :POSE_DIM].reshape(n_old, sk.NUM_BODY_JOINTS, 3)
        wt = torch.as_tensor(w)
        rot = slerp_axis_angle(aa[i0], aa[i1], wt[:, None].expand(-1, sk.NUM_BODY_JOINTS))
        transl = p[i0, TRANSL] * (1 - wt[:, None]) + p[i1, TRANSL] * wt[:, None]
        # endpoints exactly as given (slerp may return another axis-angle of the same rotation)
        rot[0], transl[0] = aa[0], p[0, TRANSL]
        if n_new > 1:
            rot[-1], transl[-1] = aa[-1], p[-1, TRANSL]
        actions = tuple(self.actions[int(round(s))] for s in src)
        return self.replace(params=torch.cat([rot.reshape(n_new, -1), transl], dim=1).numpy(), fps=fps, actions=actions)

    def to_json(self) -> dict:
        """A small summary (not the data)."""
        return {"frames": len(self), "fps": self.fps, "duration": self.duration, "source": self.source,
                "actions": sorted(set(self.actions) - {""})}  # fmt: skip

    def __repr__(self) -> str:
        return f"Motion({json.dumps(self.to_json())})"


def body_frame(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World -> body frame for one pose's joints (>= 3, 3): rotation rows x, y, z and the
    translation putting the pelvis above the origin. x = right hip (2) - left hip (1),
    horizontal; z = +z; y = z x x."""
    x = joints[sk.RIGHT_HIP] - joints[sk.LEFT_HIP]
    x = np.array([x[0], x[1], 0.0])
    norm = np.linalg.norm(x)
    if norm < 1e-8:
        raise ValueRangeError("the hips are vertically aligned; the body frame is undefined")
    x /= norm
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    pelvis = joints[sk.PELVIS]
    t = -r @ np.array([pelvis[0], pelvis[1], 0.0])
    return r, t


"""Posed bodies for the viewer: the project's body model, or a clearly labelled stand-in.

A :class:`BodyPoser` turns 69-number motion vectors (orient 3 + body pose 63 + transl 3,
Z-up world) into mesh vertices and the 22 body joints. :func:`load_body_poser` uses
:class:`ssomotion.body.model.BodyModel` (SMPL-X files or the built-in mannequin) when it
imports and loads, else :class:`CapsulePoser`: a capsule with a nose that shows the
heading, moved rigidly by the root (it ignores the body pose and says so).
"""

from __future__ import annotations

import logging
import math
from typing import Protocol

import numpy as np
from ssomotion.body.heading import heading_of_orient
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y
from ssomotion.conventions import BODY_POSE_DIM, MOTION_DIM, ORIENT, TRANSL
from ssomotion.data.rotations import rot_z, to_rotvec

log = logging.getLogger(__name__)

#: SMPL-X rest frame (y up, facing +z) -> Z-up world facing +y (the project convention).
Y_UP_TO_Z_UP = Y_UP_TO_Z_UP_FACING_Y.double().numpy()


class BodyPoser(Protocol):
    """What the viewer needs from a body model."""

    is_standin: bool
    faces: np.ndarray  # (F, 3) int64

    def describe(self) -> str: ...

    def stand_params(self, x: float, y: float, floor_z: float, heading_deg: float) -> np.ndarray:
        """``(69,) float32`` a body standing upright with its soles on ``floor_z``, pelvis over
        ``(x, y)``, facing ``heading_deg``."""
        ...

    def pose(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``params (N, 69)`` -> vertices ``(N, V, 3) float32`` and joints ``(N, 22, 3) float32``."""
        ...

    def joints(self, params: np.ndarray) -> np.ndarray:
        """``params (N, 69)`` -> joints ``(N, 22, 3) float32`` (cheaper: no mesh)."""
        ...


class ModelPoser:
    """:class:`ssomotion.body.model.BodyModel` (SMPL-X or the built-in mannequin)."""

    is_standin = False

    def __init__(self, model) -> None:
        import torch

        self.model = model
        self.faces = np.asarray(model.faces, np.int64)
        with torch.no_grad():
            rest_v = model.rest_vertices().detach().cpu().numpy().astype(np.float64)
            self.rest_pelvis = model.rest_pelvis().detach().cpu().numpy().astype(np.float64)
        #: height of the pelvis above the soles when standing, metres
        self.pelvis_height = float(self.rest_pelvis[1] - rest_v[:, 1].min())

    def describe(self) -> str:
        return self.model.describe()

    def stand_params(self, x: float, y: float, floor_z: float, heading_deg: float) -> np.ndarray:
        from ssomotion.synthesis.targets import standing_params

        return standing_params(self.model, (x, y), heading_deg, floor_z)  # the CLI's start pose

    def pose(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import torch

        with torch.no_grad():
            out = self.model(torch.as_tensor(np.asarray(params, np.float32).reshape(-1, MOTION_DIM)))
        return out.vertices.cpu().numpy().astype(np.float32), out.joints[:, :22].cpu().numpy().astype(np.float32)

    def joints(self, params: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            j = self.model.joints(torch.as_tensor(np.asarray(params, np.float32).reshape(-1, MOTION_DIM)))
        return j.cpu().numpy().astype(np.float32)


#: Rest joints of the stand-in in the body frame (x right, y forward, z up), pelvis at 0.
_STANDIN_JOINTS = np.array([
    (0.00, 0.00, 0.00), (-0.09, 0.00, -0.08), (0.09, 0.00, -0.08), (0.00, -0.01, 0.10),
    (-0.10, 0.01, -0.50), (0.10, 0.01, -0.50), (0.00, -0.01, 0.24), (-0.10, -0.02, -0.88),
    (0.10, -0.02, -0.88), (0.00, -0.01, 0.30), (-0.11, 0.12, -0.92), (0.11, 0.12, -0.92),
    (0.00, 0.00, 0.50), (-0.07, 0.00, 0.43), (0.07, 0.00, 0.43), (0.00, 0.02, 0.62),
    (-0.18, 0.00, 0.43), (0.18, 0.00, 0.43), (-0.21, 0.00, 0.17), (0.21, 0.00, 0.17),
    (-0.22, 0.02, -0.07), (0.22, 0.02, -0.07),
])  # fmt: skip


class CapsulePoser:
    """Stand-in body when no body model loads: a 1.70 m capsule with a nose (facing), placed
    rigidly at ``transl`` (taken as the pelvis) with the heading of the orient; the 63 body
    pose numbers are ignored."""

    is_standin = True
    pelvis_height = 0.93
    height = 1.70

    def __init__(self, reason: str = "") -> None:
        import trimesh

        self.reason = reason
        r = 0.17
        body = trimesh.creation.capsule(height=self.height - 2 * r, radius=r, count=[12, 12])
        body.apply_scale([1.0, 0.75, 1.0])
        body.apply_translation([0, 0, self.height / 2 - self.pelvis_height])
        nose = trimesh.creation.box(extents=[0.06, 0.10, 0.06])
        nose.apply_translation([0, 0.16, self.height - self.pelvis_height - 0.17])
        mesh = trimesh.util.concatenate([body, nose])
        self.rest_vertices = np.asarray(mesh.vertices, np.float64)
        self.faces = np.asarray(mesh.faces, np.int64)

    def describe(self) -> str:
        why = f": {self.reason}" if self.reason else ""
        return f"stand-in capsule, not a body model (no BodyModel{why})"

    def stand_params(self, x: float, y: float, floor_z: float, heading_deg: float) -> np.ndarray:
        orient = to_rotvec(rot_z(math.radians(heading_deg)) @ Y_UP_TO_Z_UP)
        body_pose = np.zeros(BODY_POSE_DIM)  # ignored by this poser
        return np.concatenate([orient, body_pose, [x, y, floor_z + self.pelvis_height]]).astype(np.float32)

    def _rigid(self, params: np.ndarray):
        p = np.asarray(params, np.float64).reshape(-1, MOTION_DIM)
        rot = np.stack([rot_z(h) for h in heading_of_orient(p[:, ORIENT])])  # (N, 3, 3)
        return rot, p[:, TRANSL]

    def pose(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rot, pelvis = self._rigid(params)
        verts = np.einsum("nij,vj->nvi", rot, self.rest_vertices) + pelvis[:, None]
        joints = np.einsum("nij,vj->nvi", rot, _STANDIN_JOINTS) + pelvis[:, None]
        return verts.astype(np.float32), joints.astype(np.float32)

    def joints(self, params: np.ndarray) -> np.ndarray:
        rot, pelvis = self._rigid(params)
        return (np.einsum("nij,vj->nvi", rot, _STANDIN_JOINTS) + pelvis[:, None]).astype(np.float32)


def load_body_poser(model_path: str | None = None) -> BodyPoser:
    """The body model's poser if ``ssomotion.body`` provides a loadable ``BodyModel``,
    else a :class:`CapsulePoser` that names the reason."""
    try:
        try:
            from ssomotion.body import BodyModel  # type: ignore[attr-defined]
        except ImportError:
            from ssomotion.body.model import BodyModel
        return ModelPoser(BodyModel(model_path))
    except Exception as e:  # the body package may be missing or half-written: never fatal here
        reason = f"{type(e).__name__}: {e}".splitlines()[0][:160]
        log.warning("viewer: no body model (%s); drawing a stand-in capsule", reason)
        return CapsulePoser(reason)


def preload() -> None:
    """Import the body model's libraries (torch, roma) now.

    Call it before any OpenGL context exists: importing torch's triton after Mesa's
    llvmpipe is loaded crashes the process (two LLVMs in one address space).
    """
    try:
        import ssomotion.body.model  # noqa: F401
    except Exception as e:  # missing or half-written: the stand-in is used later
        log.debug("viewer: body model not importable (%s)", e)
    try:
        # torch.optim imports torch._dynamo (and its compilers) on the first optimiser: the
        # rollout's foot lock makes one on a worker thread, after the 3D view's GL context
        # exists, which crashed the viewer at the end of every full rollout
        import torch._dynamo  # noqa: F401
    except Exception as e:
        log.debug("viewer: torch._dynamo not importable (%s)", e)

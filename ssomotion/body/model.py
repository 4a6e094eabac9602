"""The body model: SMPL-X (a user's licensed files) or the built-in mannequin, one code path.

:class:`BodyModel` loads a SMPL-X ``.npz`` through ``smplx.SMPLX`` - the user's file, or
the mannequin that ssomotion generates in the same format (:mod:`ssomotion.body.mannequin`)
- and poses it from the project's 69-number motion vector.

Which model (first that applies): the ``model_path`` argument, the ``SSOMOTION_SMPLX_DIR``
environment variable, else the built-in mannequin. A folder must hold
``SMPLX_{NEUTRAL,MALE,FEMALE}.npz`` (directly or in ``smplx/``); a file path is used as is.
:meth:`BodyModel.describe` says honestly which one is in use.

World convention: the project's world is **Z up**, SMPL-X's rest frame is Y up. As in the
official SSOMotion / HUMANISE data, body parameters are stored directly in the Z-up world:
``global_orient`` already contains the Y-up -> Z-up rotation (for a body upright and facing
+y it is :data:`~ssomotion.body.rotations.Y_UP_TO_Z_UP_FACING_Y`). :class:`BodyModel` adds no
hidden rotation: posed points are ``R_orient (x - J_pelvis) + J_pelvis + transl`` in the
world, with ``J_pelvis`` the rest pelvis (which is not at the origin, for SMPL-X as for the
mannequin).

The motion vector (69): global orient axis-angle (3), 21 body joints axis-angle (63),
translation (3). Jaw, eyes and hands stay at the model's mean pose, expression at zero.

:meth:`BodyModel.forward` is a fast re-implementation of ``smplx.SMPLX.forward`` on the
buffers smplx loaded (same maths: shape and pose blend shapes, joint regression, rigid
transforms, linear blend skinning); :meth:`BodyModel.smplx_forward` runs smplx's own
forward, and the tests hold the two equal. :meth:`BodyModel.joints` is forward kinematics
only (no mesh), for losses.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Mapping

import numpy as np
import torch
from torch import Tensor, nn

from ssomotion.conventions import BODY_POSE, BODY_POSE_DIM, MOTION_DIM, ORIENT, POSE_DIM, TRANSL
from ssomotion.body import skeleton as sk
from ssomotion.body.rotations import axis_angle_to_matrix
from ssomotion.errors import InputFileError, ValueRangeError

log = logging.getLogger(__name__)

ENV_SMPLX_DIR = "SSOMOTION_SMPLX_DIR"
GENDERS = ("neutral", "male", "female")
#: Arrays ``smplx.SMPLX`` reads from a ``.npz`` (with ``use_face_contour=False``).
REQUIRED_ARRAYS = (
    "v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table",
    "hands_componentsl", "hands_componentsr", "hands_meanl", "hands_meanr",
    "lmk_faces_idx", "lmk_bary_coords",
)  # fmt: skip
#: smplx picks extra joints from these vertex ids, so a model needs more vertices.
MIN_VERTICES = 9930


@dataclass
class BodyOutput:
    """Posed bodies, batched over the leading dims ``*`` of the input.

    Attributes:
        vertices: (*, V, 3) world positions.
        joints: (*, 55, 3) SMPL-X joints (the first 22 are the motion model's body joints).
        faces: (F, 3) int64 triangle indices.
        extra_joints: (*, 72, 3) or None: smplx's 21 vertex-picked keypoints (nose, eyes,
            ears, toes, heels, fingertips) then 51 face landmarks; see
            :data:`~ssomotion.body.skeleton.EXTRA_JOINT_NAMES`.
    """

    vertices: Tensor
    joints: Tensor
    faces: np.ndarray
    extra_joints: Tensor | None = None


def split_params(params: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """(..., 69) -> global_orient (..., 3), body_pose (..., 63), transl (..., 3)."""
    if params.shape[-1] != MOTION_DIM:
        raise ValueRangeError(f"body parameters must have {MOTION_DIM} numbers per frame, got shape {tuple(params.shape)}")
    return params[..., ORIENT], params[..., BODY_POSE], params[..., TRANSL]


def join_params(global_orient: Tensor, body_pose: Tensor, transl: Tensor) -> Tensor:
    """Inverse of :func:`split_params`."""
    return torch.cat([global_orient, body_pose, transl], dim=-1)


def resolve_model_file(model_path: str | Path | None, gender: str = "neutral") -> Path | None:
    """The SMPL-X ``.npz`` to load, or None for the built-in mannequin.

    Raises :class:`InputFileError` (one message listing the files looked for) when a path is
    given (argument or ``$SSOMOTION_SMPLX_DIR``) but holds no model.
    """
    if gender not in GENDERS:
        raise ValueRangeError(f"gender must be one of {', '.join(GENDERS)}, got {gender!r}")
    if model_path is None or str(model_path) == "":
        model_path = os.environ.get(ENV_SMPLX_DIR) or None
        if model_path is None:
            return None
    path = Path(model_path).expanduser()
    name = f"SMPLX_{gender.upper()}.npz"
    if path.is_file():
        if path.suffix != ".npz":
            raise InputFileError(path, f"not a SMPL-X .npz file (expected a file like {name} or a folder holding it)")
        return path
    candidates = (path / name, path / "smplx" / name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise InputFileError(
        path,
        f"no SMPL-X {gender} model: expected {candidates[0]} or {candidates[1]} "
        f"(SMPLX_NEUTRAL.npz, SMPLX_MALE.npz, SMPLX_FEMALE.npz from the SMPL-X download); "
        f"give no path and unset ${ENV_SMPLX_DIR} to use the built-in mannequin",
    )


def check_model_file(path: Path) -> bool:
    """Check that ``path`` is a SMPL-X ``.npz`` smplx can load; return whether it is a
    mannequin file. Raises :class:`InputFileError` naming what is wrong."""
    from ssomotion.body.mannequin import is_mannequin_file

    if not zipfile.is_zipfile(path):
        raise InputFileError(path, "not a readable .npz file (not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in REQUIRED_ARRAYS if k not in data.files]
            if missing:
                raise InputFileError(path, f"not a SMPL-X model: missing arrays {', '.join(missing)}")
            n_vertices = data["v_template"].shape[0]
            n_joints = data["J_regressor"].shape[0]
            mannequin = is_mannequin_file(data)
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise InputFileError(path, f"not a readable .npz file ({e})") from None
    except ValueError as e:  # pickled arrays (an old or converted file)
        raise InputFileError(path, f"cannot read it without pickle ({e}); use the official SMPL-X .npz files") from None
    if n_joints != sk.NUM_JOINTS or n_vertices < MIN_VERTICES:
        raise InputFileError(path, f"not a SMPL-X model: {n_joints} joints, {n_vertices} vertices (expected 55 joints, >= {MIN_VERTICES} vertices)")
    return mannequin


def _depth_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joints grouped by depth in the tree: [[0], [children of 0], ...]."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    return [np.flatnonzero(depth == d) for d in range(depth.max() + 1)]


def forward_kinematics(rotmats: Tensor, rest_joints: Tensor, parents: np.ndarray, levels: list[np.ndarray] | None = None) -> tuple[Tensor, Tensor]:
    """Global rotations and positions of a kinematic tree.

    rotmats: (N, J, 3, 3) local rotations; rest_joints: (N, J, 3) or (J, 3) rest positions;
    parents: (J,) with parents[0] = -1 and parents[j] < j.
    Returns world rotations (N, J, 3, 3) and world positions (N, J, 3), root at its rest
    position (add the translation outside).
    """
    levels = levels if levels is not None else _depth_levels(parents)
    n, j = rotmats.shape[:2]
    rest = rest_joints.expand(n, j, 3)
    offsets = rest - torch.cat([torch.zeros_like(rest[:, :1]), rest[:, parents[1:]]], dim=1)
    rots = torch.empty_like(rotmats)
    pos = torch.empty_like(rest)
    rots[:, 0], pos[:, 0] = rotmats[:, 0], rest[:, 0]
    for level in levels[1:]:
        par = parents[level]
        parent_rot = rots[:, par]
        rots[:, level] = parent_rot @ rotmats[:, level]
        pos[:, level] = pos[:, par] + (parent_rot @ offsets[:, level, :, None])[..., 0]
    return rots, pos


class BodyModel(nn.Module):
    """SMPL-X or the mannequin, posed from 69-number motion vectors (torch, batched).

    Args:
        model_path: a folder holding ``SMPLX_{GENDER}.npz`` (or ``smplx/SMPLX_{GENDER}.npz``),
            or the ``.npz`` itself; None: ``$SSOMOTION_SMPLX_DIR``, else the mannequin.
        gender: neutral | male | female (picks the file in a folder).
        num_betas: shape coefficients used (at most what the file has; smplx allows 10
            for files with fewer than 300 shape components, as the mannequin).
    """

    JOINT_NAMES = sk.JOINT_NAMES
    BODY_JOINT_NAMES = sk.BODY_JOINT_NAMES
    MIRROR_INDEX = sk.MIRROR_INDEX
    BODY_MIRROR_INDEX = sk.BODY_MIRROR_INDEX
    NUM_BODY_JOINTS = sk.NUM_BODY_JOINTS

    def __init__(self, model_path: str | Path | None = None, gender: str = "neutral", num_betas: int = 10, dtype: torch.dtype = torch.float32):
        super().__init__()
        import smplx

        from ssomotion.body.mannequin import mannequin_path

        user_file = resolve_model_file(model_path, gender)
        self.path = user_file if user_file is not None else mannequin_path()
        self.is_builtin = user_file is None
        self.is_mannequin = check_model_file(self.path)
        self.gender = gender
        captured = io.StringIO()
        try:
            with contextlib.redirect_stdout(captured):  # smplx prints warnings on stdout
                self.smplx = smplx.SMPLX(
                    model_path=str(self.path), gender=gender, num_betas=num_betas, num_expression_coeffs=10,
                    use_pca=False, flat_hand_mean=False, use_face_contour=False, dtype=dtype, batch_size=1,
                    create_global_orient=False, create_body_pose=False, create_betas=False, create_transl=False,
                    create_left_hand_pose=False, create_right_hand_pose=False, create_expression=False,
                    create_jaw_pose=False, create_leye_pose=False, create_reye_pose=False,
                )  # fmt: skip
        except (KeyError, AttributeError, ValueError, RuntimeError, IndexError) as e:
            raise InputFileError(self.path, f"smplx could not load it as SMPL-X ({type(e).__name__}: {e})") from None
        for line in captured.getvalue().splitlines():
            log.debug("smplx: %s", line)
        self.faces = np.asarray(self.smplx.faces, dtype=np.int64)
        self.parents = sk.PARENTS.copy()
        self._levels = _depth_levels(self.parents)
        self._body_levels = _depth_levels(self.parents[: sk.NUM_BODY_JOINTS])
        self._register_derived_buffers(dtype)

    # ------------------------------------------------------------------ set-up

    def _register_derived_buffers(self, dtype: torch.dtype) -> None:
        m = self.smplx
        file_parents = m.parents.cpu().numpy()
        if not np.array_equal(file_parents, self.parents):
            raise InputFileError(self.path, "kintree_table is not the SMPL-X joint tree")
        if torch.any(m.pose_mean[:POSE_DIM] != 0):
            raise InputFileError(self.path, "unexpected non-zero body mean pose")
        self.register_buffer("joint_template", m.J_regressor @ m.v_template, persistent=False)
        self.register_buffer("joint_shapedirs", torch.einsum("jv,vkb->jkb", m.J_regressor, m.shapedirs), persistent=False)
        tail = m.pose_mean[POSE_DIM:].reshape(-1, 3)
        self.register_buffer("tail_rotmats", axis_angle_to_matrix(tail), persistent=False)
        self.has_posedirs = bool(torch.any(m.posedirs != 0))
        extra_idx = m.vertex_joint_selector.extra_joints_idxs
        self.register_buffer("extra_vertex_ids", extra_idx.clone(), persistent=False)

    # ------------------------------------------------------------------ facts

    def describe(self) -> str:
        """Which model this is, honestly: the mannequin is never called SMPL-X."""
        if self.is_builtin:
            return "built-in mannequin (not SMPL-X)"
        if self.is_mannequin:
            return f"ssomotion mannequin (not SMPL-X) from {self.path}"
        return f"SMPL-X ({self.gender}) from {self.path}"

    @property
    def num_vertices(self) -> int:
        return int(self.smplx.v_template.shape[0])

    @property
    def num_betas(self) -> int:
        return int(self.smplx.num_betas)

    @property
    def dtype(self) -> torch.dtype:
        return self.smplx.v_template.dtype

    @property
    def device(self) -> torch.device:
        return self.smplx.v_template.device

    def rest_vertices(self, betas: Tensor | None = None) -> Tensor:
        """(V, 3) or (N, V, 3) the shaped template in SMPL-X's rest frame (y up)."""
        if betas is None:
            return self.smplx.v_template
        return self.smplx.v_template + torch.einsum("nb,vkb->nvk", self._betas(betas, betas.reshape(-1, betas.shape[-1]).shape[0]), self.smplx.shapedirs)

    def rest_joints(self, betas: Tensor | None = None) -> Tensor:
        """(55, 3) or (N, 55, 3) rest joints, SMPL-X rest frame."""
        if betas is None:
            return self.joint_template
        b = self._betas(betas, betas.reshape(-1, betas.shape[-1]).shape[0])
        return self.joint_template + torch.einsum("nb,jkb->njk", b, self.joint_shapedirs)

    def rest_pelvis(self, betas: Tensor | None = None) -> Tensor:
        """(3,) or (N, 3) the pelvis joint of the rest template (the centre of
        ``global_orient``)."""
        return self.rest_joints(betas)[..., 0, :]

    def rest_height(self) -> float:
        """Standing height of the rest template (crown to soles), metres."""
        y = self.smplx.v_template[:, 1]
        return float(y.max() - y.min())

    # ------------------------------------------------------------------ inputs

    def _as_tensor(self, x) -> Tensor:
        if not isinstance(x, Tensor):
            x = torch.from_numpy(np.array(x, dtype=np.float64))  # copies: inputs may be read-only
        return x.to(dtype=self.dtype, device=self.device)

    def _params(self, params: Tensor | np.ndarray | Mapping, betas) -> tuple[Tensor, Tensor, Tensor, Tensor | None, tuple[int, ...]]:
        """Flatten inputs to (N, 3), (N, 63), (N, 3), betas (N, nb) or None, lead dims."""
        if isinstance(params, Mapping):
            go = self._as_tensor(params["global_orient"])
            bp = self._as_tensor(params["body_pose"])
            tr = self._as_tensor(params["transl"]) if params.get("transl") is not None else torch.zeros_like(go)
            betas = params.get("betas", betas)
        else:
            go, bp, tr = split_params(self._as_tensor(params))
        lead = tuple(go.shape[:-1])
        if bp.shape[-1] != BODY_POSE_DIM or tuple(bp.shape[:-1]) != lead or tuple(tr.shape[:-1]) != lead:
            raise ValueRangeError(f"body_pose must be (..., 63) and transl (..., 3) with the orient's leading shape {lead}")
        go, bp, tr = go.reshape(-1, 3), bp.reshape(-1, BODY_POSE_DIM), tr.reshape(-1, 3)
        n = go.shape[0]
        return go, bp, tr, (None if betas is None else self._betas(betas, n)), lead

    def _betas(self, betas, n: int) -> Tensor:
        """Betas (nb',) or (..., nb') with nb' <= num_betas -> (n, num_betas), zero-padded."""
        b = self._as_tensor(betas)
        if b.shape[-1] > self.num_betas:
            raise ValueRangeError(f"{b.shape[-1]} betas given, the model uses {self.num_betas}")
        b = torch.nn.functional.pad(b, (0, self.num_betas - b.shape[-1])).reshape(-1, self.num_betas)
        return b.expand(n, -1) if b.shape[0] == 1 else b

    # ------------------------------------------------------------------ posing

    def forward(self, params, betas=None, extra_joints: bool = False) -> BodyOutput:
        """Posed mesh and joints.

        params: (*, 69) tensor / array, or a dict with global_orient (*, 3), body_pose
        (*, 63), transl (*, 3), optional betas; betas: (nb,) or (*, nb), None = mean shape.
        Returns vertices (*, V, 3), joints (*, 55, 3), faces, and with ``extra_joints``
        the 72 smplx keypoints (*, 72, 3).
        """
        go, bp, tr, b, lead = self._params(params, betas)
        n, m = go.shape[0], self.smplx
        rotmats = self._rotmats(go, bp)
        if b is None:
            v_shaped, rest = m.v_template.expand(n, -1, -1), self.joint_template.expand(n, -1, -1)
        else:
            v_shaped = m.v_template + torch.einsum("nb,vkb->nvk", b, m.shapedirs)
            rest = self.joint_template + torch.einsum("nb,jkb->njk", b, self.joint_shapedirs)
        if self.has_posedirs:
            ident = torch.eye(3, dtype=self.dtype, device=self.device)
            pose_feature = (rotmats[:, 1:] - ident).reshape(n, -1)
            v_shaped = v_shaped + (pose_feature @ m.posedirs).reshape(n, -1, 3)
        world_rot, world_pos = forward_kinematics(rotmats, rest, self.parents, self._levels)
        vertices = skin(m.lbs_weights, world_rot, world_pos, rest, v_shaped)
        extra = self._extra_joints(vertices) + tr[:, None] if extra_joints else None
        vertices = vertices + tr[:, None]
        joints = world_pos + tr[:, None]
        return BodyOutput(
            vertices=vertices.reshape(*lead, -1, 3),
            joints=joints.reshape(*lead, sk.NUM_JOINTS, 3),
            faces=self.faces,
            extra_joints=None if extra is None else extra.reshape(*lead, -1, 3),
        )

    def joints(self, params, betas=None) -> Tensor:
        """The 22 body joints (*, 22, 3) by forward kinematics only (no mesh): cheap, for
        losses. Equal to ``forward(params).joints[..., :22, :]``."""
        go, bp, tr, b, lead = self._params(params, betas)
        rotmats = axis_angle_to_matrix(torch.cat([go, bp], dim=1).reshape(-1, sk.NUM_BODY_JOINTS, 3))
        rest = self.joint_template[: sk.NUM_BODY_JOINTS]
        if b is not None:
            rest = rest + torch.einsum("nb,jkb->njk", b, self.joint_shapedirs[: sk.NUM_BODY_JOINTS])
        _, pos = forward_kinematics(rotmats, rest, self.parents[: sk.NUM_BODY_JOINTS], self._body_levels)
        return (pos + tr[:, None]).reshape(*lead, sk.NUM_BODY_JOINTS, 3)

    def smplx_forward(self, params, betas=None) -> BodyOutput:
        """The same as :meth:`forward`, through ``smplx.SMPLX.forward`` itself (slower;
        the reference the tests compare against)."""
        go, bp, tr, b, lead = self._params(params, betas)
        n = go.shape[0]
        zeros = lambda k: torch.zeros(n, k, dtype=self.dtype, device=self.device)  # noqa: E731
        out = self.smplx(
            betas=b if b is not None else zeros(self.num_betas), global_orient=go, body_pose=bp, transl=tr,
            left_hand_pose=zeros(45), right_hand_pose=zeros(45), jaw_pose=zeros(3), leye_pose=zeros(3),
            reye_pose=zeros(3), expression=zeros(self.smplx.num_expression_coeffs), return_shaped=False,
        )  # fmt: skip
        return BodyOutput(
            vertices=out.vertices.reshape(*lead, -1, 3),
            joints=out.joints[:, : sk.NUM_JOINTS].reshape(*lead, sk.NUM_JOINTS, 3),
            faces=self.faces,
            extra_joints=out.joints[:, sk.NUM_JOINTS :].reshape(*lead, -1, 3),
        )

    def _rotmats(self, go: Tensor, bp: Tensor) -> Tensor:
        """(N, 55, 3, 3): orient and body rotations, jaw/eyes/hands at the mean pose."""
        n = go.shape[0]
        body = axis_angle_to_matrix(torch.cat([go, bp], dim=1).reshape(n, sk.NUM_BODY_JOINTS, 3))
        return torch.cat([body, self.tail_rotmats.expand(n, -1, -1, -1)], dim=1)

    def _extra_joints(self, vertices: Tensor) -> Tensor:
        """(N, 72, 3) smplx's vertex keypoints then face landmarks."""
        m = self.smplx
        picks = vertices[:, self.extra_vertex_ids]
        corners = vertices[:, m.faces_tensor[m.lmk_faces_idx]]  # (N, 51, 3 corners, 3)
        lmk = torch.einsum("nlkc,lk->nlc", corners, m.lmk_bary_coords)
        return torch.cat([picks, lmk], dim=1)


def skin(weights: Tensor, world_rot: Tensor, world_pos: Tensor, rest_joints: Tensor, rest_vertices: Tensor) -> Tensor:
    """Linear blend skinning.

    weights: (V, J); world_rot (N, J, 3, 3) and world_pos (N, J, 3) from
    :func:`forward_kinematics`; rest_joints (N, J, 3); rest_vertices (N, V, 3).
    Each joint moves a rest point x to ``R_j (x - rest_j) + pos_j``; the vertex transform is
    the weighted sum of the joints' 3x4 matrices. Returns (N, V, 3).
    """
    n, j = world_rot.shape[:2]
    t = world_pos - (world_rot @ rest_joints[..., None])[..., 0]
    a = torch.cat([world_rot, t[..., None]], dim=-1)  # (N, J, 3, 4)
    blended = (weights @ a.permute(1, 0, 2, 3).reshape(j, n * 12)).reshape(-1, n, 3, 4)  # (V, N, 3, 4)
    homo = torch.cat([rest_vertices.transpose(0, 1), torch.ones_like(rest_vertices[..., :1]).transpose(0, 1)], dim=-1)
    return (blended @ homo[..., None])[..., 0].transpose(0, 1)


class PointSkinner:
    """Posed body joints and a few mesh vertices from one 22-joint forward-kinematics pass.

    SMPL-X's 33 joints beyond the body (jaw, eyes, fingers) stay at their mean pose, so
    each is rigidly attached to its nearest body ancestor ``b``: its skinning transform is
    ``A_b @ A0_j``, with ``A0_j`` its transform when the body joints are at rest. Folding
    ``w_vj * A0_j`` into ``b``'s column gives, per vertex, one homogeneous rest point per
    body joint, ``P_vb``, and the posed vertex ``v = sum_b A_b P_vb`` -- exactly the model's
    linear blend skinning of those vertices (tested against :meth:`BodyModel.forward`),
    without the 55-joint chain or the full mesh. Mean shape; pose blend shapes are applied
    when the model has them.

    Args:
        body: a :class:`BodyModel`.
        ids: ``(K,)`` vertex indices.
    """

    def __init__(self, body: BodyModel, ids: Tensor):
        m = body.smplx
        nb = sk.NUM_BODY_JOINTS
        self.body = body
        self.ids = torch.as_tensor(ids, dtype=torch.int64, device=body.device)
        zeros = torch.zeros(1, 3, dtype=body.dtype, device=body.device)
        rot0, pos0 = forward_kinematics(body._rotmats(zeros, zeros.new_zeros(1, BODY_POSE_DIM)), body.joint_template[None],
                                        body.parents, body._levels)
        a0 = torch.zeros(len(body.parents), 4, 4, dtype=body.dtype, device=body.device)
        a0[:, :3, :3] = rot0[0]
        a0[:, :3, 3] = pos0[0] - (rot0[0] @ body.joint_template[..., None])[..., 0]
        a0[:, 3, 3] = 1.0
        ancestor = np.arange(len(body.parents))
        for j in range(nb, len(body.parents)):
            ancestor[j] = ancestor[body.parents[j]]
        weights = m.lbs_weights[self.ids]  # (K, 55)
        fold = torch.zeros(len(self.ids), nb, 4, 4, dtype=body.dtype, device=body.device)
        fold.index_add_(1, torch.as_tensor(ancestor, device=body.device), weights[..., None, None] * a0)
        self.fold = fold  # (K, 22, 4, 4)
        self.rest = body.joint_template[:nb]
        rest_h = torch.cat([m.v_template[self.ids], torch.ones_like(m.v_template[self.ids, :1])], dim=-1)
        self.rest_h = rest_h  # (K, 4)
        self.points_rest = fold @ rest_h[:, None, :, None]  # (K, 22, 4, 1)
        if body.has_posedirs:
            ident = torch.eye(3, dtype=body.dtype, device=body.device)
            self.tail_feature = (body.tail_rotmats - ident).reshape(-1)
            self.posedirs = m.posedirs.reshape(m.posedirs.shape[0], -1, 3)[:, self.ids]  # (F, K, 3)

    def __call__(self, params: Tensor) -> tuple[Tensor, Tensor]:
        """``params (N, 69)`` -> joints ``(N, 22, 3)`` and vertices ``(N, K, 3)``, world."""
        nb = sk.NUM_BODY_JOINTS
        go, bp, tr = split_params(params)
        n = params.shape[0]
        rotmats = axis_angle_to_matrix(torch.cat([go, bp], dim=1).reshape(n, nb, 3))
        rot, pos = forward_kinematics(rotmats, self.rest, self.body.parents[:nb], self.body._body_levels)
        a = torch.cat([rot, (pos - (rot @ self.rest[..., None])[..., 0])[..., None]], dim=-1)  # (N, 22, 3, 4)
        if self.body.has_posedirs:
            ident = torch.eye(3, dtype=params.dtype, device=params.device)
            feature = torch.cat([(rotmats[:, 1:] - ident).reshape(n, -1), self.tail_feature.expand(n, -1)], dim=1)
            offset = torch.einsum("nf,fkc->nkc", feature, self.posedirs)
            x = self.rest_h + torch.nn.functional.pad(offset, (0, 1))  # (N, K, 4)
            points = torch.einsum("kbij,nkj->nkbi", self.fold, x)
            verts = torch.einsum("nbij,nkbj->nki", a, points)
        else:
            # the same points for every frame: one (K, 88) @ (88, N*3) product (a batched
            # einsum over expanded points costs about four times as much, forward and backward)
            k = len(self.ids)
            rest = self.points_rest[..., 0].reshape(k, nb * 4)
            verts = (rest @ a.permute(1, 3, 0, 2).reshape(nb * 4, n * 3)).reshape(k, n, 3).transpose(0, 1)
        return pos + tr[:, None], verts + tr[:, None]


@lru_cache(maxsize=4)
def default_body_model(model_path: str | None = None, gender: str = "neutral") -> BodyModel:
    """A shared :class:`BodyModel` (loading costs a fraction of a second)."""
    return BodyModel(model_path, gender)

"""AMASS sequences, SMPL-X "G" release: one ``.npz`` per sequence.

Arrays: ``poses (N, 165)`` axis-angle (global orient 3, body 63, jaw 3, eyes 6, hands 90),
``trans (N, 3)``, ``betas``, ``gender``, ``mocap_frame_rate`` (older files:
``mocap_framerate``). The SMPL-X G release is Z-up, as the project's world, so the body
parameters are used as they are. SMPL-H files (156 pose numbers: no jaw or eyes) are
recognised and refused with a message saying so.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import torch

from ssomotion.body.motion import Motion
from ssomotion.conventions import POSE_DIM, TRANSL
from ssomotion.data.clips import check_finite
from ssomotion.data.retarget import TARGET_FPS, floor_offset, shift_up
from ssomotion.errors import InputFileError

SMPLX_POSE_DIM = 165
SMPLH_POSE_DIM = 156


def load_amass_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of an AMASS ``.npz`` (``poses``, ``trans``, ``betas``, ``gender``,
    ``fps``), checked. Raises :class:`InputFileError` for anything else, saying SMPL-H for
    SMPL-H files."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such AMASS file")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "poses" not in files or "trans" not in files:
                raise InputFileError(path, f"not an AMASS sequence: needs 'poses' and 'trans', has {sorted(files)}")
            poses, trans = z["poses"], z["trans"]
            model_type = str(z["surface_model_type"]) if "surface_model_type" in files else ""
            rate_key = "mocap_frame_rate" if "mocap_frame_rate" in files else "mocap_framerate" if "mocap_framerate" in files else None
            fps = float(z[rate_key]) if rate_key else None
            betas = z["betas"] if "betas" in files else None
            gender = str(z["gender"]) if "gender" in files else "neutral"
    except InputFileError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise InputFileError(path, f"not a readable .npz file ({type(e).__name__}: {e})") from None
    except ValueError as e:  # object arrays would need pickle
        raise InputFileError(path, f"cannot read it without pickle ({e})") from None
    if (poses.ndim == 2 and poses.shape[1] == SMPLH_POSE_DIM) or model_type.lower().startswith("smplh"):
        raise InputFileError(path, f"this is an SMPL-H sequence ({poses.shape[-1]} pose numbers per frame), not SMPL-X (165): use the AMASS SMPL-X G release")
    if poses.ndim != 2 or poses.shape[1] != SMPLX_POSE_DIM:
        raise InputFileError(path, f"poses must be (N, {SMPLX_POSE_DIM}) SMPL-X axis-angles, got {poses.shape}")
    if trans.shape != (len(poses), 3):
        raise InputFileError(path, f"trans must be ({len(poses)}, 3), got {trans.shape}")
    if len(poses) == 0:
        raise InputFileError(path, "zero-length clip (0 frames)")
    if fps is None:
        raise InputFileError(path, "no frame rate: expected 'mocap_frame_rate' or 'mocap_framerate'")
    if not (np.isfinite(fps) and fps > 0):
        raise InputFileError(path, f"frame rate must be > 0, got {fps}")
    return {"poses": poses.astype(np.float64), "trans": trans.astype(np.float64), "betas": betas, "gender": gender, "fps": fps}


def amass_key(path: str | Path) -> str:
    """A name shared by an AMASS file and its BABEL ``feat_p``: the subject folder and the
    file stem without ``_poses`` / ``_stageii`` (e.g. ``07/07_01``), lower case."""
    p = Path(str(path).replace("\\", "/"))
    stem = p.stem
    for suffix in ("_poses", "_stageii", "_stagei"):
        stem = stem.removesuffix(suffix)
    return f"{p.parent.name}/{stem}".lower()


def keep_mean_shape(params: np.ndarray, betas: np.ndarray | None, body_model) -> np.ndarray:
    """Drop the subject's shape: shift ``transl`` so the pelvis stays where the shaped body
    had it (exact for real SMPL-X files; the mannequin's shape space is not SMPL-X's, so there
    the parameters are kept as they are)."""
    if betas is None or body_model.is_mannequin:
        return params
    b = torch.as_tensor(np.asarray(betas, dtype=np.float32)[: body_model.num_betas])[None]
    with torch.no_grad():
        delta = (body_model.rest_pelvis(b)[0] - body_model.rest_pelvis()).double().cpu().numpy()
    out = params.copy()
    out[:, TRANSL] += delta
    return out


def read_amass(path: str | Path, body_model, fps: float = TARGET_FPS) -> Motion:
    """An AMASS SMPL-X sequence as a 30 fps :class:`~ssomotion.body.motion.Motion` (mean
    body shape, soles on the floor, unlabelled). A sequence with NaN or infinite frames is
    rejected (:class:`InputFileError` naming the clip)."""
    path = Path(path)
    a = load_amass_arrays(path)
    params = np.concatenate([a["poses"][:, :POSE_DIM], a["trans"]], axis=1)
    check_finite(params, path, f"amass/{amass_key(path)}")
    m = Motion(keep_mean_shape(params, a["betas"], body_model), fps=a["fps"], source=f"amass:{path.name}")
    if m.fps != fps:
        m = m.resample(fps)
    return shift_up(m, -floor_offset(m, body_model))

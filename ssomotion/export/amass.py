"""AMASS-style SMPL-X ``.npz``: the layout of the AMASS SMPL-X G release.

Arrays written:

* ``poses (T, 165) float64``: axis-angle, radians, SMPL-X joint order: global orient (3),
  21 body joints (63), then jaw (3), eyes (6) and hands (90), which are zeros (flat hands,
  as AMASS files are read, with ``flat_hand_mean=True``; ssomotion's own bodies show the
  model's mean hand pose);
* ``trans (T, 3) float64``: metres, SMPL-X's ``transl`` (added after the pose is applied
  about the rest pelvis, as ssomotion's own ``transl``);
* ``betas (B,) float64`` (the clip's shape, else zeros: the mean shape), ``gender``
  (the body model's), ``mocap_frame_rate`` (the clip's fps), ``surface_model_type`` =
  ``"smplx"``.

The world is Z up, as AMASS is and as ssomotion's is, so the parameters are written as they
are: :func:`ssomotion.data.readers.amass.read_amass` reads the file back to the same
``params`` (it also rests the soles on the floor, which leaves a clip that stands on the
floor unchanged).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ssomotion.conventions import POSE_DIM, TRANSL
from ssomotion.data.readers.amass import SMPLX_POSE_DIM
from ssomotion.io import save_npz

SURFACE_MODEL_TYPE = "smplx"


def amass_arrays(motion, body_model) -> dict[str, np.ndarray]:
    """The AMASS arrays of ``motion`` (a :class:`~ssomotion.body.motion.Motion`) for
    ``body_model`` (gender, number of betas)."""
    params = motion.params.astype(np.float64)
    poses = np.zeros((len(params), SMPLX_POSE_DIM))
    poses[:, :POSE_DIM] = params[:, :POSE_DIM]
    betas = np.zeros(body_model.num_betas)
    if motion.betas is not None:
        betas = np.asarray(motion.betas, dtype=np.float64)
    return {
        "poses": poses,
        "trans": params[:, TRANSL].copy(),
        "betas": betas,
        "gender": np.array(body_model.gender),
        "mocap_frame_rate": np.array(float(motion.fps)),
        "surface_model_type": np.array(SURFACE_MODEL_TYPE),
    }


def write_amass(motion, path: str | Path, body_model) -> Path:
    """Write ``motion`` as an AMASS-style SMPL-X ``.npz`` at ``path`` (atomic)."""
    return save_npz(path, **amass_arrays(motion, body_model))

"""Bodies: the SMPL-X kinematic tree, the body model (real SMPL-X or the built-in
mannequin), the :class:`Motion` clip type and its one file format
(:mod:`ssomotion.body.motion_file`).

Conventions (see :mod:`ssomotion.body.model`): the world is Z up; body parameters are SMPL-X
parameters stored directly in that world (``global_orient`` includes the Y-up -> Z-up
rotation); a frame is 69 numbers: orient (3), 21 body joints (63), translation (3).

Names are imported lazily (PEP 562), so :mod:`ssomotion.body.actions` loads without torch.
"""

from __future__ import annotations

from ssomotion.lazy import lazy_exports

_EXPORTS = {
    "ACTIONS": "actions",
    "BodyModel": "model", "BodyOutput": "model", "default_body_model": "model",
    "Motion": "motion",
    "MotionFile": "motion_file", "read_motion_file": "motion_file", "write_motion_file": "motion_file",
    "BODY_JOINT_NAMES": "skeleton", "JOINT_NAMES": "skeleton", "MIRROR_INDEX": "skeleton", "PARENTS": "skeleton",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

"""Bodies: the SMPL-X kinematic tree, the body model (real SMPL-X or the built-in
mannequin), and the :class:`Motion` clip type.

Conventions (see :mod:`ssomotion.body.model`): the world is Z up; body parameters are SMPL-X
parameters stored directly in that world (``global_orient`` includes the Y-up -> Z-up
rotation); a frame is 69 numbers: orient (3), 21 body joints (63), translation (3).
"""

from ssomotion.body.model import BodyModel, BodyOutput, default_body_model
from ssomotion.body.motion import ACTIONS, Motion
from ssomotion.body.skeleton import BODY_JOINT_NAMES, JOINT_NAMES, MIRROR_INDEX, PARENTS

__all__ = [
    "ACTIONS",
    "BODY_JOINT_NAMES",
    "BodyModel",
    "BodyOutput",
    "JOINT_NAMES",
    "MIRROR_INDEX",
    "Motion",
    "PARENTS",
    "default_body_model",
]

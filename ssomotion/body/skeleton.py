"""The SMPL-X kinematic tree: joint names, parents, left/right maps.

These are the facts of the SMPL-X format (55 joints), shared by real SMPL-X files and the
built-in mannequin. The first :data:`NUM_BODY_JOINTS` = 22 joints (pelvis .. right wrist)
are the ones the motion model drives: 1 global orientation + 21 body-joint rotations.

Rest-pose frame (SMPL-X's own): y up, the body faces +z, the body's left side is +x.
"""

from __future__ import annotations

import numpy as np

#: The 55 SMPL-X joints, in file order.
JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "jaw", "left_eye", "right_eye",
    "left_index1", "left_index2", "left_index3", "left_middle1", "left_middle2", "left_middle3",
    "left_pinky1", "left_pinky2", "left_pinky3", "left_ring1", "left_ring2", "left_ring3",
    "left_thumb1", "left_thumb2", "left_thumb3",
    "right_index1", "right_index2", "right_index3", "right_middle1", "right_middle2", "right_middle3",
    "right_pinky1", "right_pinky2", "right_pinky3", "right_ring1", "right_ring2", "right_ring3",
    "right_thumb1", "right_thumb2", "right_thumb3",
)  # fmt: skip

NUM_JOINTS = 55
#: Joints driven by the 69-number motion vector (global orient + 21 body joints).
NUM_BODY_JOINTS = 22
BODY_JOINT_NAMES: tuple[str, ...] = JOINT_NAMES[:NUM_BODY_JOINTS]



def _hand_parents(wrist: int, first: int) -> list[int]:
    """Parents of a hand's 15 joints: five 3-joint finger chains hanging off the wrist."""
    return [p for f in range(5) for p in (wrist, first + 3 * f, first + 3 * f + 1)]


#: Parent of each joint (-1 for the pelvis), the SMPL-X ``kintree_table[0]``.
PARENTS: np.ndarray = np.array(
    [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15]
    + _hand_parents(20, 25)
    + _hand_parents(21, 40),
    dtype=np.int64,
)
BODY_PARENTS: np.ndarray = PARENTS[:NUM_BODY_JOINTS]


def _mirror_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


#: ``MIRROR_INDEX[j]`` is the joint that ``j`` becomes under a left/right mirror.
MIRROR_INDEX: np.ndarray = np.array([JOINT_NAMES.index(_mirror_name(n)) for n in JOINT_NAMES], dtype=np.int64)
BODY_MIRROR_INDEX: np.ndarray = MIRROR_INDEX[:NUM_BODY_JOINTS]
LEFT_INDICES: np.ndarray = np.array([i for i, n in enumerate(JOINT_NAMES) if n.startswith("left_")], dtype=np.int64)
RIGHT_INDICES: np.ndarray = MIRROR_INDEX[LEFT_INDICES]

#: Body joints by role (indices into the 22 body joints).
PELVIS, LEFT_HIP, RIGHT_HIP = 0, 1, 2
NECK = 12
from ssomotion.conventions import FOOT_JOINTS  # noqa: E402,F401 - ankles and feet (contact / skating terms)

#: The 21 extra joints smplx appends after the 55 (vertex picks), then 51 face landmarks.
EXTRA_JOINT_NAMES: tuple[str, ...] = (
    "nose", "right_eye_surface", "left_eye_surface", "right_ear", "left_ear",
    "left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel",
    "left_thumb_tip", "left_index_tip", "left_middle_tip", "left_ring_tip", "left_pinky_tip",
    "right_thumb_tip", "right_index_tip", "right_middle_tip", "right_ring_tip", "right_pinky_tip",
)  # fmt: skip
NUM_FACE_LANDMARKS = 51


def joint_index(name: str) -> int:
    """Index of the SMPL-X joint called ``name``."""
    return JOINT_NAMES.index(name)

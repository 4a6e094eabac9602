"""The project's shared facts, defined once (imports nothing heavy: the viewer, the data
tools and the library all read them from here).

Motion layout, per frame, 69 numbers (:data:`MOTION_DIM`): global orient axis-angle (3,
:data:`ORIENT`), 21 body joints axis-angle (63, :data:`BODY_POSE`), translation (3,
:data:`TRANSL`), metres, world frame Z up; at :data:`FPS` frames per
second. The model sees rounds of :data:`ROUND_FRAMES` frames, the first
:data:`HISTORY_FRAMES` of which come from the round before, and samples each in
:data:`DEFAULT_STEPS` denoising steps (the official sampler's respacing).
"""

from __future__ import annotations

#: Frames per second of every motion (official data, corpus, rollouts, videos).
FPS = 30
#: Numbers per frame of a motion, and its named slices.
MOTION_DIM = 69
ORIENT = slice(0, 3)
BODY_POSE = slice(3, 66)
TRANSL = slice(66, 69)
POSE_DIM = 66  # global orient + body pose
BODY_POSE_DIM = 63  # 21 body joints axis-angle
#: Body joints (pelvis + 21) whose rotations a motion holds.
NUM_BODY_JOINTS = 22
#: Action classes, index = the dataset's ``action`` id (official order).
ACTIONS: tuple[str, ...] = ("walk", "sit", "stand_up", "lie")
#: Ankles and feet (official order: left / right ankle, left / right foot).
FOOT_JOINTS: tuple[int, ...] = (7, 8, 10, 11)
#: Frames of one model round (the model's window) and the history frames it starts from.
ROUND_FRAMES = 30
HISTORY_FRAMES = 5
#: Denoising steps of a round unless the user asks for others.
DEFAULT_STEPS = 50

__all__ = ["FPS", "MOTION_DIM", "ORIENT", "BODY_POSE", "TRANSL", "POSE_DIM", "BODY_POSE_DIM", "NUM_BODY_JOINTS", "ACTIONS",
           "FOOT_JOINTS", "ROUND_FRAMES", "HISTORY_FRAMES", "DEFAULT_STEPS"]

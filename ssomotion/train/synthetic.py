"""A small synthetic corpus with the exact item layout of the real one (tests, smoke runs).

Items are dicts: ``motion (30, 69) float32``, ``joints (30, 22, 3) float32``, ``action``
int64 (0 walk, 1 sit, 2 stand_up, 3 lie), ``scene_valid`` float32, ``dir_hint (66,)
float32``, ``goal (3,) float32`` and for each of the five model planes ``{plane}_depth (H, W)
float32``, ``{plane}_rgb (H, W, 3) uint8``, ``{plane}_label (H, W) int64``.

Motions are simple but plausible: walking (legs swinging, moving forward 0.7-1.1 m/s),
sitting down, standing up and lying, from the body model's named poses with a little
per-clip noise, canonicalised to the first frame (pelvis at the origin, facing +y). One
item in ``motion_only_every`` is motion-only (``scene_valid = 0``, empty maps); the others
get a box in front of the body in their maps.
"""

from __future__ import annotations

import numpy as np
import torch

from ssomotion.conventions import BODY_POSE, MOTION_DIM, ORIENT, TRANSL
from ssomotion.model.config import FPS, NUM_FRAMES
from ssomotion.occupancy.config import DEFAULT_GRID
from ssomotion.occupancy.triplane import MODEL_PLANES

_PLANE_SHAPES = {p: ((DEFAULT_GRID.shape[1], DEFAULT_GRID.shape[0]) if p == "down" else (DEFAULT_GRID.shape[2], DEFAULT_GRID.shape[0])) for p in MODEL_PLANES}
EMPTY_DEPTH = DEFAULT_GRID.empty_depth * DEFAULT_GRID.spacing


def direction_hint(joints: np.ndarray, action: int) -> np.ndarray:
    """``(66,)`` official direction hint of a clip's joints ``(T, 22, 3)``: last minus first
    frame (pelvis only, repeated, for walking), each vector's norm clipped to <= 1."""
    d = np.repeat(joints[-1, :1] - joints[0, :1], joints.shape[1], 0) if action == 0 else joints[-1] - joints[0]
    n = np.linalg.norm(d, axis=1, keepdims=True)
    eps = 1e-8
    return (d / (n + eps) * (np.clip(n, 0, 1) + eps)).reshape(-1).astype(np.float32)


class SyntheticCorpus(torch.utils.data.Dataset):
    """``n`` deterministic synthetic clips (see the module docstring)."""

    def __init__(self, n: int = 64, seed: int = 0, body=None, motion_only_every: int = 8):
        from ssomotion.body.model import default_body_model

        self.body = body if body is not None else default_body_model()
        self.n, self.seed, self.motion_only_every = n, seed, motion_only_every
        rng = np.random.default_rng(seed)
        self.actions = np.arange(n) % 4
        self.motion = np.stack([self._clip(int(a), rng) for a in self.actions]).astype(np.float32)
        with torch.no_grad():
            joints = self.body.joints(torch.as_tensor(self.motion).reshape(-1, MOTION_DIM)).reshape(n, NUM_FRAMES, 22, 3)
            self.motion[:, :, TRANSL] -= joints[:, :1, :1, :].numpy().reshape(n, 1, 3)  # pelvis of frame 0 at the origin
            joints = self.body.joints(torch.as_tensor(self.motion).reshape(-1, MOTION_DIM))
            self.joints = joints.reshape(n, NUM_FRAMES, 22, 3).numpy()

    def _clip(self, action: int, rng: np.random.Generator) -> np.ndarray:
        from ssomotion.body.poses import named_pose

        s = np.linspace(0, 1, NUM_FRAMES)[:, None]
        body_only = np.zeros(MOTION_DIM)
        body_only[BODY_POSE] = 1.0
        noise = rng.normal(0, 0.03, MOTION_DIM) * body_only
        if action == 0:  # walk: blend the walk pose with its leg-swapped twin, move forward
            walk, stand = named_pose("walk"), named_pose("stand")
            phase = np.sin(2 * np.pi * rng.uniform(0.8, 1.2) * s + rng.uniform(0, 2 * np.pi))
            params = stand + (walk - stand) * phase
            params[:, ORIENT] = walk[ORIENT]
            params[:, 67] += rng.uniform(0.7, 1.1) * s[:, 0] * (NUM_FRAMES - 1) / FPS
        elif action in (1, 2):  # sit down / stand up
            a, b = (named_pose("stand"), named_pose("sit")) if action == 1 else (named_pose("sit"), named_pose("stand"))
            w = 0.5 - 0.5 * np.cos(np.pi * s)
            params = a + (b - a) * w
            drop = 0.45 * (w if action == 1 else 1 - w)
            params[:, 68] -= drop[:, 0]
            params[:, 67] -= 0.15 * (w if action == 1 else 1 - w)[:, 0]
        else:  # lie: small breathing sway
            params = np.repeat(named_pose("lie")[None], NUM_FRAMES, 0)
            params[:, 6:9] += 0.05 * np.sin(2 * np.pi * s)
        return params + noise

    def __len__(self) -> int:
        return self.n

    def scene_valid(self, i: int) -> bool:
        return (i % self.motion_only_every) != self.motion_only_every - 1

    def _maps(self, i: int) -> dict[str, np.ndarray]:
        rng = np.random.default_rng((self.seed, i))
        valid = self.scene_valid(i)
        out = {}
        for p in MODEL_PLANES:
            h, w = _PLANE_SHAPES[p]
            depth = np.full((h, w), EMPTY_DEPTH, np.float32)
            rgb = np.zeros((h, w, 3), np.uint8)
            label = np.zeros((h, w), np.int64)
            if valid:  # a box: a rectangle of constant depth, colour and class
                r0, c0 = rng.integers(0, h // 2), rng.integers(0, w // 2)
                r1, c1 = r0 + rng.integers(5, h // 2), c0 + rng.integers(5, w // 2)
                depth[r0:r1, c0:c1] = rng.uniform(0.3, 1.8)
                rgb[r0:r1, c0:c1] = rng.integers(0, 256, 3)
                label[r0:r1, c0:c1] = rng.integers(1, 137)
            out[f"{p}_depth"], out[f"{p}_rgb"], out[f"{p}_label"] = depth, rgb, label
        return out

    def __getitem__(self, i: int) -> dict[str, np.ndarray | int | float]:
        a = int(self.actions[i])
        item = {
            "motion": self.motion[i],
            "joints": self.joints[i].astype(np.float32),
            "action": np.int64(a),
            "scene_valid": np.float32(1.0 if self.scene_valid(i) else 0.0),
            "dir_hint": direction_hint(self.joints[i], a),
            "goal": self.joints[i, -1, 0].astype(np.float32),
        }
        item.update(self._maps(i))
        return item


def random_batch(batch_size: int, seed: int = 0, scene_valid: float = 1.0, num_classes: int = 137) -> dict[str, torch.Tensor]:
    """A batch ``(B, ...)`` of random inputs in the collated corpus layout (shape tests,
    benchmarks): random motion, joints, actions, direction hints, maps; plus a random
    ``joint_hint`` / ``joint_hint_mask``."""
    g = torch.Generator().manual_seed(seed)
    b = batch_size
    out: dict[str, torch.Tensor] = {
        "motion": 0.3 * torch.randn(b, NUM_FRAMES, MOTION_DIM, generator=g),
        "joints": torch.randn(b, NUM_FRAMES, 22, 3, generator=g),
        "action": torch.randint(0, 4, (b,), generator=g),
        "scene_valid": torch.full((b,), float(scene_valid)),
        "dir_hint": torch.randn(b, 66, generator=g).clamp(-1, 1),
        "goal": torch.randn(b, 3, generator=g),
    }
    out["joint_hint"] = out["joints"].clone()
    out["joint_hint_mask"] = torch.rand(b, NUM_FRAMES, 22, generator=g) < 0.1
    for p in MODEL_PLANES:
        h, w = _PLANE_SHAPES[p]
        out[f"{p}_depth"] = EMPTY_DEPTH * torch.rand(b, h, w, generator=g)
        out[f"{p}_rgb"] = torch.randint(0, 256, (b, h, w, 3), generator=g, dtype=torch.uint8)
        out[f"{p}_label"] = torch.randint(0, num_classes, (b, h, w), generator=g)
    return out

"""The model's input: one typed batch, :class:`ModelInput`, that the denoiser encodes
(:meth:`~ssomotion.model.denoiser.SSOMotionModel.encode_conditions`), the diffusion samples
from (its known frames in-paint) and the scene guidance steers by (its joint hints).

Where it is built, one place per path:

* training (the DataLoader's collated dicts, :mod:`ssomotion.data.dataset` /
  :mod:`ssomotion.train.synthetic`): :meth:`ModelInput.from_batch`, in
  :func:`~ssomotion.train.loop.train_step`;
* sampling one round (the rollout's rounds, the prediction benchmark's window):
  :func:`round_input`.

All tensors have the batch first (B samples) and are in the sample's canonical frame
(its anchor frame's body frame; metres). T = 30 frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import torch
from torch import Tensor

from ssomotion.errors import ValueRangeError
from ssomotion.model.scene_encoder import scene_map_keys


@dataclass
class ModelInput:
    """One batch of model inputs.

    Attributes:
        action: ``(B,) int64`` index into :data:`~ssomotion.model.config.ACTIONS`
            (0 walk, 1 sit, 2 stand_up, 3 lie).
        joint_hint: ``(B, T, 22, 3) float32`` (or ``(B, T, 66)``) joint positions to hit,
            metres; None: nothing hinted.
        joint_hint_mask: ``(B, T, 22) bool`` which joints of ``joint_hint`` are given; None
            with a hint: a joint counts as given where its xyz is non-zero (the official rule).
        dir_hint: ``(B, 66) float32`` per-joint goal minus current joint at the anchor
            (metres, norm clipped), for the control branch; None: zeros.
        scene_valid: ``(B,) float32`` 1 for a sample with a scene, 0 for motion-only.
        maps: the 15 tri-plane maps, keyed ``{plane}_{depth|rgb|label}``
            (:func:`~ssomotion.model.scene_encoder.scene_map_keys`, plane in
            :data:`~ssomotion.occupancy.triplane.MODEL_PLANES`): ``depth (B, H, W) float32``
            metres, ``rgb (B, H, W, 3) uint8``, ``label (B, H, W) int64`` vocabulary ids.
            The scene counts only with both ``maps`` and ``scene_valid`` (else: no scene).
        known: ``(B, T, 69) float32`` motion known for in-painting (history frames, a
            target pose), None for none; ``known_mask`` ``(B, T)`` (or ``(B, T, 69)``)
            bool: where it is known.
    """

    action: Tensor
    joint_hint: Tensor | None = None
    joint_hint_mask: Tensor | None = None
    dir_hint: Tensor | None = None
    scene_valid: Tensor | None = None
    maps: Mapping[str, Tensor] | None = None
    known: Tensor | None = None
    known_mask: Tensor | None = None

    def __post_init__(self) -> None:
        if self.maps is not None and set(self.maps) != set(scene_map_keys()):
            missing = sorted(set(scene_map_keys()) - set(self.maps))
            extra = sorted(set(self.maps) - set(scene_map_keys()))
            raise ValueRangeError(f"ModelInput.maps needs exactly the 15 scene map keys (missing {missing}, unknown {extra})")
        if (self.known is None) != (self.known_mask is None):
            raise ValueRangeError("ModelInput: known and known_mask go together")

    @property
    def batch_size(self) -> int:
        return int(self.action.reshape(-1).shape[0])

    @property
    def has_scene(self) -> bool:
        """Whether the batch carries the scene maps (and ``scene_valid``)."""
        return self.maps is not None and self.scene_valid is not None

    def _apply(self, fn) -> "ModelInput":
        changes = {f.name: (None if (v := getattr(self, f.name)) is None else fn(v))
                   for f in dataclasses.fields(self) if f.name != "maps"}
        maps = None if self.maps is None else {k: fn(v) for k, v in self.maps.items()}
        return ModelInput(maps=maps, **changes)

    def to(self, device) -> "ModelInput":
        """Every tensor on ``device`` (dtypes kept)."""
        return self._apply(lambda x: x.to(device))

    def rows(self, n: int) -> "ModelInput":
        """A batch of one sample repeated to ``n`` rows."""
        if self.batch_size != 1:
            raise ValueRangeError(f"ModelInput.rows repeats a batch of one sample, this one has {self.batch_size}")
        return self._apply(lambda x: x.repeat(n, *([1] * (x.dim() - 1))))

    def replace(self, **changes) -> "ModelInput":
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_batch(cls, batch: Mapping[str, Tensor]) -> "ModelInput":
        """From a dict in the collated corpus layout (:mod:`ssomotion.data.dataset`, plus
        optional ``joint_hint`` / ``joint_hint_mask``); keys it does not know (``motion``,
        ``joints``, ``goal``, ...) are ignored. The maps are taken only when all 15 are there."""
        keys = scene_map_keys()
        maps = {k: batch[k] for k in keys} if all(k in batch for k in keys) else None
        return cls(action=batch["action"], joint_hint=batch.get("joint_hint"), joint_hint_mask=batch.get("joint_hint_mask"),
                   dir_hint=batch.get("dir_hint"), scene_valid=batch.get("scene_valid"), maps=maps)


def round_input(action, joint_hint: np.ndarray, joint_hint_mask: np.ndarray, dir_hint: np.ndarray,
                maps: Mapping[str, np.ndarray], known: np.ndarray, known_mask: np.ndarray,
                semantics: bool = True) -> ModelInput:
    """The input of one sampling round of B samples, all with a scene: ``action (B,)``
    ints, ``joint_hint (B, T, 22, 3)`` / ``joint_hint_mask (B, T, 22)``, ``dir_hint (B, 66)``,
    the 15 ``maps`` (each ``(B, ...)``), ``known (B, T, 69)`` / ``known_mask (B, T)``; the
    labels are zeroed unless ``semantics``."""
    scene = {}
    for k in scene_map_keys():
        v = torch.as_tensor(np.asarray(maps[k]))
        scene[k] = v if semantics or not k.endswith("_label") else torch.zeros_like(v)
    b = len(action)
    return ModelInput(
        action=torch.as_tensor(np.asarray(action, np.int64)),
        joint_hint=torch.as_tensor(joint_hint),
        joint_hint_mask=torch.as_tensor(joint_hint_mask),
        dir_hint=torch.as_tensor(dir_hint),
        scene_valid=torch.ones(b),
        maps=scene,
        known=torch.as_tensor(known),
        known_mask=torch.as_tensor(known_mask),
    )

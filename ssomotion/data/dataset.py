"""The training dataset over a built corpus folder (:mod:`ssomotion.data.corpus`).

``MotionCorpus(dir, split, paired_ratio=7)`` mixes scene-paired windows (x ``paired_ratio``)
with motion-only windows (x1), as the official control-branch loader does. Each item is a
dict (the DataLoader collates them; :meth:`ssomotion.model.inputs.ModelInput.from_batch`
turns a collated batch into the model's input)::

    motion      (30, 69) float32   canonical at the anchor (first) frame
    joints      (30, 22, 3) float32
    action      int64              0 walk, 1 sit, 2 stand_up, 3 lie
    scene_valid float32            1 scene-paired, 0 motion-only
    dir_hint    (66,) float32      per-joint goal - current at the anchor, norm clipped
    goal        (3,) float32       pelvis goal, canonical frame
    {plane}_depth (H, W) float32   metres, for the five MODEL_PLANES
    {plane}_rgb   (H, W, 3) uint8
    {plane}_label (H, W) int64     global vocabulary ids

Tri-plane maps are computed on load (:func:`~ssomotion.occupancy.triplane.triplane_fast`,
a few milliseconds) from the room's cached SSO at the sample's anchor frame; motion-only
items get all-zero maps.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from ssomotion.data.corpus import FORMAT, MANIFEST
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.occupancy import BodyFrame, load_occupancy, triplane_fast
from ssomotion.occupancy.config import DEFAULT_GRID
from ssomotion.occupancy.triplane import MODEL_PLANES

KINDS = ("mixed", "paired", "base")
ITEM_KEYS = ("motion", "joints", "action", "scene_valid", "dir_hint", "goal") + tuple(
    f"{p}_{c}" for p in MODEL_PLANES for c in ("depth", "rgb", "label")
)
_BASE_KEYS = ("motion", "joints", "action", "goal", "dir_hint", "source", "clip", "start")
_PAIRED_KEYS = _BASE_KEYS + ("room_seed", "anchor_pelvis", "anchor_heading", "goal_joints", "target")


def plane_shape(plane: str) -> tuple[int, int]:
    """``(H, W)`` of a tri-plane map (``down``: y by x; the side planes: z by x or y)."""
    nx, ny, nz = DEFAULT_GRID.shape
    return (ny, nx) if plane in ("down", "up") else (nz, ny if plane in ("neg_x", "pos_x") else nx)


def read_manifest(root: str | Path) -> dict:
    """The corpus manifest, checked."""
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise InputFileError(path, "no corpus manifest here (build one with `ssomotion data build --out DIR`)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputFileError(path, f"unreadable corpus manifest ({e})") from None
    if manifest.get("format") != FORMAT:
        raise InputFileError(path, f"not an ssomotion corpus manifest (format {manifest.get('format')!r}, expected {FORMAT!r})")
    return manifest


def _load_shards(root: Path, files: list[str], keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    for name in files:
        path = root / name
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in keys if k not in z.files]
                if missing:
                    raise InputFileError(path, f"corpus shard lacks {missing}")
                for k in keys:
                    parts[k].append(z[k])
        except FileNotFoundError:
            raise InputFileError(path, "corpus shard missing (rebuild the corpus)") from None
        except (OSError, ValueError) as e:
            raise InputFileError(path, f"unreadable corpus shard ({e})") from None
    return {k: (np.concatenate(v) if v else np.zeros((0,), np.float32)) for k, v in parts.items()}


@lru_cache(maxsize=16)
def _room_occupancy(path: str):
    return load_occupancy(path)


class MotionCorpus(torch.utils.data.Dataset):
    """Windows of a built corpus.

    Args:
        root: the corpus folder.
        split: ``train`` or ``test`` (held-out clips / rooms).
        paired_ratio: scene-paired items per motion-only item in ``mixed`` mode.
        kind: ``mixed`` (scene-paired x ratio + motion-only x1; default for ``train``),
            ``paired`` (scene-paired only; default for ``test``: the prediction benchmark),
            ``base`` (motion-only only, for the base model).

    In ``mixed`` mode the length is ``(ratio + 1) * ceil(n_paired / ratio)``: every
    scene-paired window once per epoch; the motion-only windows cycle, shifted by
    :meth:`set_epoch`.
    """

    def __init__(self, root: str | Path, split: str = "train", paired_ratio: int = 7, kind: str | None = None):
        if split not in ("train", "test"):
            raise ValueRangeError(f"split must be train or test, got {split!r}")
        kind = kind or ("mixed" if split == "train" else "paired")
        if kind not in KINDS:
            raise ValueRangeError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        if kind == "mixed" and paired_ratio < 1:
            raise ValueRangeError(f"paired_ratio must be >= 1 in mixed mode, got {paired_ratio}")
        self.root = Path(root)
        self.manifest = read_manifest(self.root)
        self.split, self.kind, self.ratio = split, kind, int(paired_ratio)
        shards = self.manifest["shards"]
        self.base = _load_shards(self.root / "base", shards["base"].get(split, []), _BASE_KEYS) if kind != "paired" else None
        self.paired = (_load_shards(self.root / "paired", shards.get("paired", {}).get(split, []), _PAIRED_KEYS)
                       if kind != "base" else None)  # fmt: skip
        self.n_base = 0 if self.base is None else len(self.base["action"])
        self.n_paired = 0 if self.paired is None else len(self.paired["action"])
        if kind == "mixed" and self.n_paired == 0:
            self.kind = kind = "base"  # nothing scene-paired: motion-only
        if len(self) == 0:
            raise InputFileError(self.root, f"the {split} split has no {kind} windows")
        self.epoch = 0

    # ------------------------------------------------------------------ indexing
    def __len__(self) -> int:
        if self.kind == "base":
            return self.n_base
        if self.kind == "paired":
            return self.n_paired
        blocks = -(-self.n_paired // self.ratio)
        return blocks * (self.ratio + 1) if self.n_base else self.n_paired

    def set_epoch(self, epoch: int) -> None:
        """Shift which motion-only windows a mixed epoch uses."""
        self.epoch = int(epoch)

    def locate(self, i: int) -> tuple[str, int]:
        """``("paired" | "base", row)`` of item ``i``."""
        if not 0 <= i < len(self):
            raise IndexError(i)
        if self.kind == "base":
            return "base", i
        if self.kind == "paired" or not self.n_base:
            return "paired", i % self.n_paired
        block, slot = divmod(i, self.ratio + 1)
        if slot < self.ratio:
            return "paired", (block * self.ratio + slot) % self.n_paired
        blocks = -(-self.n_paired // self.ratio)
        return "base", (block + self.epoch * blocks) % self.n_base

    # ------------------------------------------------------------------ items
    def __getitem__(self, i: int) -> dict:
        part, row = self.locate(int(i))
        src = self.paired if part == "paired" else self.base
        item = {
            "motion": src["motion"][row].astype(np.float32),
            "joints": src["joints"][row].astype(np.float32),
            "action": np.int64(src["action"][row]),
            "scene_valid": np.float32(1.0 if part == "paired" else 0.0),
            "dir_hint": src["dir_hint"][row].astype(np.float32),
            "goal": src["goal"][row].astype(np.float32),
        }
        item.update(self.maps(row) if part == "paired" else empty_maps())
        return item

    def anchor(self, row: int) -> BodyFrame:
        """The world anchor frame of scene-paired window ``row``."""
        return BodyFrame(self.paired["anchor_pelvis"][row].astype(np.float64), float(self.paired["anchor_heading"][row]))

    def room_file(self, seed: int) -> Path:
        return self.root / self.manifest["rooms"].get("dir", "paired/rooms") / f"room_{int(seed):05d}.npz"

    def occupancy(self, row: int):
        """The SSO of scene-paired window ``row``'s room (cached per process)."""
        return _room_occupancy(str(self.room_file(self.paired["room_seed"][row])))

    def maps(self, row: int) -> dict[str, np.ndarray]:
        """The five model planes of scene-paired window ``row`` at its anchor frame."""
        arrays = triplane_fast(self.occupancy(row), self.anchor(row)).to_arrays()
        out = {}
        for p in MODEL_PLANES:
            out[f"{p}_depth"] = arrays[f"{p}_depth"].astype(np.float32)
            out[f"{p}_rgb"] = arrays[f"{p}_rgb"].astype(np.uint8)
            out[f"{p}_label"] = arrays[f"{p}_label"].astype(np.int64)
        return out


def empty_maps() -> dict[str, np.ndarray]:
    """All-zero maps of a motion-only item."""
    out = {}
    for p in MODEL_PLANES:
        h, w = plane_shape(p)
        out[f"{p}_depth"] = np.zeros((h, w), np.float32)
        out[f"{p}_rgb"] = np.zeros((h, w, 3), np.uint8)
        out[f"{p}_label"] = np.zeros((h, w), np.int64)
    return out


def open_corpus(path: str | Path, stage: str = "control", split: str = "train", paired_ratio: int = 7) -> MotionCorpus:
    """The dataset a training stage reads: ``base`` -> motion-only windows; ``control`` ->
    the scene-paired x7 + motion-only x1 mix."""
    if stage not in ("base", "control"):
        raise ValueRangeError(f"stage must be base or control, got {stage!r}")
    return MotionCorpus(path, split=split, paired_ratio=paired_ratio, kind="base" if stage == "base" else "mixed")

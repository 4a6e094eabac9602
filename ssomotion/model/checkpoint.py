"""Model checkpoints: weights plus everything needed to rebuild and check them.

A checkpoint (``torch.save`` of plain data, read back with ``weights_only=True``) holds:

- ``format``, ``stage`` (``base`` | ``control``), ``step``;
- the full :class:`ModelConfig` and :class:`DiffusionConfig` (and the training settings);
- the label table it was trained with: text encoder name, width, vocabulary, vocabulary
  hash, number of classes and the SHA-256 of the embeddings;
- the body model used for the velocity loss (:meth:`BodyModel.describe`) and the corpus
  manifest hash;
- the weights (and the EMA weights, optimizer and RNG state for resuming).

Writes are atomic (:func:`ssomotion.io.atomic_path`). Loading a checkpoint whose label
table, config or weights do not fit raises one :class:`~ssomotion.errors.InputFileError`
naming the file and the difference.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch

from ssomotion.errors import InputFileError
from ssomotion.io import atomic_path
from ssomotion.model.config import DiffusionConfig, ModelConfig, from_dict, to_dict
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.semantics.table import LabelTable

FORMAT = "ssomotion.checkpoint/1"
STAGES = ("base", "control")


def table_info(table: LabelTable) -> dict[str, Any]:
    """What a checkpoint records of its label table."""
    emb = np.ascontiguousarray(table.embeddings, dtype=np.float32)
    return {
        "encoder": table.encoder,
        "dim": int(table.dim),
        "vocabulary": table.vocabulary,
        "vocabulary_hash": table.vocabulary_hash,
        "num_classes": len(table),
        "embeddings_sha256": hashlib.sha256(emb.tobytes()).hexdigest(),
    }


def table_tensor(table: LabelTable) -> torch.Tensor:
    """``(num_classes, C_h) float32`` a writable copy of the table's embeddings."""
    return torch.tensor(np.array(table.embeddings, dtype=np.float32))


@dataclass
class Checkpoint:
    """A checkpoint's content (see the module docstring)."""

    stage: str
    step: int
    model_cfg: ModelConfig
    diffusion_cfg: DiffusionConfig
    table: dict[str, Any]
    body_model: str
    model_state: dict[str, torch.Tensor]
    corpus_hash: str | None = None
    ema_state: dict[str, torch.Tensor] | None = None
    optimizer_state: dict | None = None
    train: dict[str, Any] = field(default_factory=dict)
    rng_state: torch.Tensor | None = None
    path: Path | None = None

    def to_payload(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "stage": self.stage,
            "step": int(self.step),
            "model_config": to_dict(self.model_cfg),
            "diffusion_config": to_dict(self.diffusion_cfg),
            "label_table": dict(self.table),
            "body_model": self.body_model,
            "corpus_hash": self.corpus_hash,
            "model": self.model_state,
            "ema": self.ema_state,
            "optimizer": self.optimizer_state,
            "train": dict(self.train),
            "rng_state": self.rng_state,
            "versions": {"torch": str(torch.__version__)},
        }


def save_checkpoint(path: str | Path, ckpt: Checkpoint) -> Path:
    """Write ``ckpt`` to ``path`` atomically; return the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(ckpt.to_payload(), tmp)
    return path


def export_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """Write an inference-only copy of ``src`` to ``dst``: the EMA weights (when kept) as the
    model weights, without optimizer, EMA and RNG state (about a third of the size)."""
    import dataclasses

    ckpt = read_checkpoint(src)
    slim = dataclasses.replace(ckpt, model_state=ckpt.ema_state or ckpt.model_state, ema_state=None,
                               optimizer_state=None, rng_state=None,
                               train={**ckpt.train, "exported_from": Path(src).name, "weights": "ema" if ckpt.ema_state else "raw"})
    return save_checkpoint(dst, slim)


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises:
        InputFileError: missing, unreadable, not an ssomotion checkpoint, or a config that
            this version cannot rebuild.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such checkpoint file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # pickle / zip / format errors
        raise InputFileError(path, f"not a readable checkpoint ({type(e).__name__}: {_reason(e)})") from None
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        fmt = data.get("format") if isinstance(data, Mapping) else type(data).__name__
        raise InputFileError(path, f"not an ssomotion model checkpoint (format {fmt!r}, expected {FORMAT!r})")
    try:
        ckpt = Checkpoint(
            stage=data["stage"],
            step=int(data["step"]),
            model_cfg=from_dict(ModelConfig, data["model_config"]),
            diffusion_cfg=from_dict(DiffusionConfig, data["diffusion_config"]),
            table=dict(data["label_table"]),
            body_model=str(data["body_model"]),
            model_state=data["model"],
            corpus_hash=data.get("corpus_hash"),
            ema_state=data.get("ema"),
            optimizer_state=data.get("optimizer"),
            train=dict(data.get("train") or {}),
            rng_state=data.get("rng_state"),
            path=path,
        )
    except (KeyError, TypeError, ValueError) as e:
        raise InputFileError(path, f"checkpoint content is incomplete or from another version ({type(e).__name__}: {e})") from None
    if ckpt.stage not in STAGES:
        raise InputFileError(path, f"unknown training stage {ckpt.stage!r}, expected one of {STAGES}")
    return ckpt


def _reason(e: Exception) -> str:
    """The informative line of a (possibly many-line) torch.load error."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return next((ln for ln in lines if "error" in ln.lower()), lines[0] if lines else "")[:300]


def check_table(ckpt: Checkpoint, table: LabelTable, where: str | Path | None = None) -> None:
    """Raise :class:`InputFileError` unless ``table`` is the label table ``ckpt`` was trained with."""
    want, got = ckpt.table, table_info(table)
    keys = ("encoder", "dim", "vocabulary_hash", "num_classes", "embeddings_sha256")
    diff = [k for k in keys if want.get(k) != got[k]]
    if diff:
        describe = lambda d: f"{d.get('encoder')} {d.get('dim')}-d, vocabulary {d.get('vocabulary')} ({d.get('vocabulary_hash')}), {d.get('num_classes')} classes"  # noqa: E731
        raise InputFileError(
            where or ckpt.path or "checkpoint",
            f"label table mismatch ({', '.join(diff)} differ): the checkpoint was trained with {describe(want)}, "
            f"got {describe(got)}; use the checkpoint's table or retrain",
        )


def check_config(ckpt: Checkpoint, expected: ModelConfig, what: str = "requested model") -> None:
    """Raise :class:`InputFileError` if the checkpoint's denoiser / scene dims differ from ``expected``'s."""
    a, b = ckpt.model_cfg, expected
    diffs = [f"{k}: checkpoint {getattr(a.denoiser, k)} vs {getattr(b.denoiser, k)}" for k in to_dict(a.denoiser) if getattr(a.denoiser, k) != getattr(b.denoiser, k)]
    diffs += [f"scene.{k}: checkpoint {getattr(a.scene, k)} vs {getattr(b.scene, k)}" for k in to_dict(a.scene) if getattr(a.scene, k) != getattr(b.scene, k)]
    if diffs:
        raise InputFileError(ckpt.path or "checkpoint", f"model dimensions differ from the {what} ({'; '.join(diffs[:4])})")


def load_state(model: torch.nn.Module, state: Mapping[str, torch.Tensor], where: str | Path, prefix: str = "") -> None:
    """Load ``state`` into ``model`` exactly: any missing / unexpected key or shape
    difference raises one :class:`InputFileError` naming a few of them."""
    own = model.state_dict()
    missing = [k for k in own if prefix + k not in state]
    unexpected = [k for k in state if k.startswith(prefix) and k[len(prefix):] not in own]
    shapes = [f"{k} {tuple(state[prefix + k].shape)} vs {tuple(v.shape)}" for k, v in own.items()
              if prefix + k in state and tuple(state[prefix + k].shape) != tuple(v.shape)]
    if missing or unexpected or shapes:
        parts = []
        if shapes:
            parts.append(f"shapes differ: {', '.join(shapes[:3])}")
        if missing:
            parts.append(f"missing {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
        if unexpected:
            parts.append(f"unexpected {', '.join(unexpected[:3])}{' ...' if len(unexpected) > 3 else ''}")
        raise InputFileError(where, f"weights do not fit the model ({'; '.join(parts)})")
    model.load_state_dict({k: state[prefix + k] for k in own})


def build_model(ckpt: Checkpoint, table: LabelTable | None = None, use_ema: bool = True, device: str | torch.device = "cpu") -> SSOMotionModel:
    """The model of ``ckpt`` with its (EMA, when present and ``use_ema``) weights, in eval mode.

    ``table`` defaults to the shipped :func:`~ssomotion.semantics.table.default_table`; it
    must be the one the checkpoint was trained with (checked for control checkpoints).
    """
    emb = None
    if ckpt.model_cfg.control:
        if table is None:
            from ssomotion.semantics.table import default_table

            table = default_table()
        check_table(ckpt, table)
        emb = table_tensor(table)
    model = SSOMotionModel(ckpt.model_cfg, emb)
    state = ckpt.ema_state if (use_ema and ckpt.ema_state is not None) else ckpt.model_state
    load_state(model, state, ckpt.path or "checkpoint")
    return model.to(device).eval()


def load_model(path: str | Path, table: LabelTable | None = None, use_ema: bool = True, device: str | torch.device = "cpu") -> tuple[SSOMotionModel, Checkpoint]:
    """Read ``path`` and build its model (see :func:`build_model`)."""
    ckpt = read_checkpoint(path)
    return build_model(ckpt, table, use_ema, device), ckpt

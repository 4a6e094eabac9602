"""The training loop of both stages (one loop; the stage only changes the model and lr).

- ``base``: the base denoiser on motion-only clips (action + masked joint hints).
- ``control``: base + control branch trained jointly (official), starting from a base
  checkpoint; the corpus mixes scene-paired and motion-only clips.

AdamW, gradient clipping, optional EMA of the weights, seeded, resumable (model, EMA,
optimizer, step and RNG state are in the checkpoint), a tqdm bar with the loss, periodic
atomic checkpoints (``OUT/last.pt``), and Ctrl-C or SIGTERM saves before returning.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from dataclasses import asdict, dataclass
from dataclasses import replace as dc_replace
from pathlib import Path
from typing import Iterator

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.model.checkpoint import Checkpoint, check_config, check_table, load_state, read_checkpoint, save_checkpoint, table_info, table_tensor
from ssomotion.model.config import DiffusionConfig, ModelConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.model.inputs import ModelInput
from ssomotion.semantics.table import LabelTable
from ssomotion.train.masking import random_joint_hint

log = logging.getLogger(__name__)

#: Official learning rates and step counts of the two stages.
STAGE_LR = {"base": 1e-4, "control": 1e-5}
STAGE_STEPS = {"base": 600_000, "control": 400_000}
LAST = "last.pt"


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (official: batch 64, AdamW, base 600k steps at lr 1e-4, control
    400k at 1e-5, no weight decay).

    Attributes:
        steps, lr: None = the stage's official value (:data:`STAGE_STEPS`, :data:`STAGE_LR`).
        ema_decay: None = no EMA; else the decay of the weight average (e.g. 0.9999).
        grad_clip: max global gradient norm (None = no clipping).
        save_every: write ``last.pt`` every this many steps (and at the end).
        keep_every: also keep ``step_XXXXXXXX.pt`` every this many steps (None = never).
    """

    stage: str = "base"
    steps: int | None = None
    batch_size: int = 64
    lr: float | None = None
    weight_decay: float = 0.0
    grad_clip: float | None = 1.0
    ema_decay: float | None = None
    seed: int = 0
    save_every: int = 1000
    keep_every: int | None = None
    num_workers: int = 0
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.stage not in STAGE_LR:
            raise ValueRangeError(f"training stage must be one of {', '.join(STAGE_LR)}, got {self.stage!r}")
        if self.steps is None:
            object.__setattr__(self, "steps", STAGE_STEPS[self.stage])
        if self.lr is None:
            object.__setattr__(self, "lr", STAGE_LR[self.stage])
        if self.steps < 1 or self.batch_size < 1 or self.save_every < 1 or not self.lr > 0:
            raise ValueRangeError("steps, batch size and save interval must be >= 1, lr > 0")
        if self.ema_decay is not None and not 0 < self.ema_decay < 1:
            raise ValueRangeError(f"EMA decay must lie in (0, 1), got {self.ema_decay}")


@dataclass
class TrainResult:
    step: int
    loss: float
    checkpoint: Path
    interrupted: bool = False


def corpus_hash(dataset: Dataset, corpus_dir: str | Path | None = None) -> str | None:
    """The corpus hash recorded in checkpoints: the manifest's ``hashes.corpus`` (the
    :mod:`ssomotion.data.dataset` corpus), else a ``manifest_hash`` attribute, else the
    SHA-256 (16 hex) of ``corpus_dir/manifest.json``, else None (synthetic data)."""
    manifest = getattr(dataset, "manifest", None)
    if isinstance(manifest, dict) and isinstance(manifest.get("hashes"), dict) and manifest["hashes"].get("corpus"):
        return str(manifest["hashes"]["corpus"])
    h = getattr(dataset, "manifest_hash", None)
    if h:
        return str(h)
    if corpus_dir is not None and (Path(corpus_dir) / "manifest.json").is_file():
        return hashlib.sha256((Path(corpus_dir) / "manifest.json").read_bytes()).hexdigest()[:16]
    return None


class EMA:
    """Exponential moving average of a model's floating-point state."""

    def __init__(self, model: torch.nn.Module, decay: float, state: dict | None = None):
        self.decay = decay
        self.state = {k: v.detach().clone() for k, v in model.state_dict().items()} if state is None else {k: v.clone() for k, v in state.items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        for k, v in model.state_dict().items():
            if v.is_floating_point():
                self.state[k].lerp_(v.detach(), 1 - self.decay)
            else:
                self.state[k].copy_(v)


def _batches(dataset: Dataset, cfg: TrainConfig, start_step: int, rank: int = 0, world: int = 1) -> Iterator[dict]:
    """Endless shuffled batches (whole batches only); the order of epoch e is a permutation
    seeded by (seed, e), so a resumed run continues the same order. A dataset with
    ``set_epoch`` (the mixed corpus: which motion-only windows an epoch uses) is told the epoch.
    With ``world`` processes each global batch is split: this process gets every
    ``world``-th clip of it from ``rank`` on."""
    n = len(dataset)
    per_epoch = n // cfg.batch_size
    if per_epoch == 0:
        raise ValueRangeError(f"the corpus has {n} clips, fewer than one batch of {cfg.batch_size}")
    epoch, skip = divmod(start_step, per_epoch)
    while True:
        if hasattr(dataset, "set_epoch"):
            dataset.set_epoch(epoch)
        order = torch.randperm(n, generator=torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch))
        order = order[skip * cfg.batch_size : per_epoch * cfg.batch_size][rank::world].tolist()
        yield from DataLoader(dataset, batch_size=cfg.batch_size // world, sampler=order, drop_last=True, num_workers=cfg.num_workers)
        epoch, skip = epoch + 1, 0


def _to_device(batch: dict, device: str) -> dict:
    return {k: (v.to(device) if torch.is_tensor(v) else v) for k, v in batch.items()}


def train(
    dataset: Dataset,
    out_dir: str | Path,
    cfg: TrainConfig,
    table: LabelTable,
    body,
    model_cfg: ModelConfig | None = None,
    diffusion_cfg: DiffusionConfig = DiffusionConfig(),
    base_checkpoint: str | Path | None = None,
    resume: str | Path | None = None,
    corpus_dir: str | Path | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train (or resume training) and write checkpoints under ``out_dir``.

    Args:
        dataset: items in the corpus layout (see :mod:`ssomotion.train.synthetic`).
        cfg: training settings.
        table: the label table (recorded in the checkpoint; used by the scene encoder).
        body: a body model with a differentiable ``joints(params (N, 69)) -> (N, 22, 3)`` and
            ``describe()``.
        model_cfg: the model to build (base stage; for control it defaults to the base
            checkpoint's denoiser with the control branch).
        base_checkpoint: control stage: the trained base to start from.
        resume: a checkpoint of this run to continue from (its config wins; a different
            requested config is an error).

    Under ``torchrun`` (several processes) the model trains in DDP
    (:mod:`ssomotion.train.distributed`): ``cfg.batch_size`` is the global batch.
    """
    from ssomotion.train import distributed

    info = distributed.from_env(cfg.device)
    info.split_batch(cfg.batch_size)
    if info.device != cfg.device:
        cfg = dc_replace(cfg, device=info.device)
        body = body.to(info.device)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    ckpt = read_checkpoint(resume) if resume else None
    model_cfg = _resolve_config(cfg, model_cfg, ckpt, base_checkpoint)
    emb = table_tensor(table) if model_cfg.control else None
    model = SSOMotionModel(model_cfg, emb).to(cfg.device)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ema = EMA(model, cfg.ema_decay) if cfg.ema_decay else None
    step = 0
    if ckpt is not None:
        if ckpt.stage != cfg.stage:
            raise InputFileError(resume, f"is a {ckpt.stage} checkpoint, cannot resume the {cfg.stage} stage from it")
        if model_cfg.control:
            check_table(ckpt, table)
        load_state(model, ckpt.model_state, resume)
        if ckpt.optimizer_state is not None:
            opt.load_state_dict(ckpt.optimizer_state)
            for g in opt.param_groups:
                g["lr"] = cfg.lr
        if ema is not None:
            ema = EMA(model, cfg.ema_decay, ckpt.ema_state)
        if ckpt.rng_state is not None:
            torch.set_rng_state(ckpt.rng_state)
        step = ckpt.step
        log.info("resuming %s training at step %d from %s", cfg.stage, step, resume)
        if ckpt.body_model != body.describe():
            log.warning("resuming with another body model (%s) than the run used (%s)", body.describe(), ckpt.body_model)
        if ckpt.corpus_hash != corpus_hash(dataset, corpus_dir):
            log.warning("resuming on another corpus (hash %s) than the run used (%s)", corpus_hash(dataset, corpus_dir), ckpt.corpus_hash)
    elif base_checkpoint is not None:
        _start_from_base(model, base_checkpoint)
    elif cfg.stage == "control":
        raise ValueRangeError("the control stage starts from a trained base: give the base checkpoint")

    if info.active:  # the same weights everywhere (DDP broadcasts them), own timesteps and noise
        torch.manual_seed(cfg.seed * 7919 + info.rank * 104_729 + step)
    net = distributed.wrap(model, info)
    diffusion = GaussianDiffusion(diffusion_cfg)
    meta = dict(table=table_info(table), body_model=body.describe(), corpus_hash=corpus_hash(dataset, corpus_dir))
    path = out_dir / LAST

    def save(at: int) -> Path:
        if not info.is_main:
            return path
        c = Checkpoint(
            stage=cfg.stage, step=at, model_cfg=model_cfg, diffusion_cfg=diffusion_cfg,
            model_state={k: v.detach().cpu() for k, v in model.state_dict().items()},
            ema_state=None if ema is None else {k: v.cpu() for k, v in ema.state.items()},
            optimizer_state=opt.state_dict(), train=asdict(cfg), rng_state=torch.get_rng_state(), **meta,
        )  # fmt: skip
        save_checkpoint(path, c)
        if cfg.keep_every and at % cfg.keep_every == 0:
            save_checkpoint(out_dir / f"step_{at:08d}.pt", c)
        return path

    from tqdm.auto import tqdm

    bar = tqdm(total=cfg.steps, initial=step, desc=f"train {cfg.stage}", unit="step", disable=not progress or not info.is_main,
               dynamic_ncols=True)
    loss_log = (out_dir / "losses.csv").open("a") if info.is_main else open(os.devnull, "w")  # step, loss, running mean
    if info.is_main and loss_log.tell() == 0:
        loss_log.write("step,loss,running\n")
    running = math.nan
    model.train()
    batches = _batches(dataset, cfg, step, info.rank, info.world)
    interrupted = False
    restore = _terminate_as_interrupt()
    try:
        while step < cfg.steps:
            batch = _to_device(next(batches), cfg.device)
            loss = distributed.mean(train_step(net, diffusion, batch, body, opt, cfg), info)
            if ema is not None:
                ema.update(model)
            step += 1
            running = loss if math.isnan(running) else 0.98 * running + 0.02 * loss
            bar.update(1)
            bar.set_postfix(loss=f"{running:.4f}")
            loss_log.write(f"{step},{loss:.6f},{running:.6f}\n")
            if step % cfg.save_every == 0 or step == cfg.steps:
                save(step)
    except KeyboardInterrupt:
        interrupted = True
        save(step)
        log.warning("interrupted at step %d; saved %s", step, path)
    finally:
        restore()
        bar.close()
        loss_log.close()
    if info.is_main and not path.exists():
        save(step)
    distributed.check_in_sync(model, info)
    distributed.finish(info)
    return TrainResult(step=step, loss=running, checkpoint=path, interrupted=interrupted)


def _terminate_as_interrupt():
    """Make SIGTERM (``kill``, a cluster's pre-emption) stop training like Ctrl-C -- save the
    checkpoint and return -- also for a run in the background, where the shell ignores
    SIGINT. Returns the function that restores the previous handler."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    return lambda: signal.signal(signal.SIGTERM, previous)


def train_step(model: torch.nn.Module, diffusion: GaussianDiffusion, batch: dict, body, opt: torch.optim.Optimizer, cfg: TrainConfig) -> float:
    """One optimisation step on ``batch`` (a collated corpus dict: ``motion``, ``joints``,
    optional ``frame_mask``, and the model's inputs, read by
    :meth:`~ssomotion.model.inputs.ModelInput.from_batch` with a random joint hint from
    ``joints``); returns the mean loss. ``model`` is the
    :class:`SSOMotionModel` or its DDP wrapper (the conditions are encoded inside its
    forward, so DDP sees every parameter's gradient)."""
    motion = batch["motion"].float()
    hint, mask = random_joint_hint(batch["joints"].float())
    cond = ModelInput.from_batch(batch).replace(joint_hint=hint, joint_hint_mask=mask)
    t = diffusion.sample_timesteps(motion.shape[0], device=motion.device)
    losses = diffusion.training_losses(model, motion, cond, t, body.joints, frame_mask=batch.get("frame_mask"))
    loss = losses["loss"].mean()
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.grad_clip:
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
    opt.step()
    return float(loss.detach())


def _resolve_config(cfg: TrainConfig, requested: ModelConfig | None, ckpt: Checkpoint | None, base_checkpoint) -> ModelConfig:
    """The model config of the run: a resumed checkpoint's (checked against ``requested``),
    else ``requested``, else the base checkpoint's with the control branch added."""
    if ckpt is not None:
        if requested is not None:
            check_config(ckpt, requested, "requested model")
        return ckpt.model_cfg
    if cfg.stage == "base":
        want = requested or ModelConfig.from_preset("small")
        if want.control:
            raise ValueRangeError("the base stage trains the base denoiser only (no control branch)")
        return want
    if requested is not None:
        return replace(requested, control=True)
    if base_checkpoint is not None:
        return replace(read_checkpoint(base_checkpoint).model_cfg, control=True)
    raise ValueRangeError("the control stage needs a base checkpoint")


def _start_from_base(model: SSOMotionModel, base_checkpoint: str | Path) -> None:
    """Load a base checkpoint's (EMA when present) base weights; ControlNet-copy the control
    branch from them when the config asks for it."""
    base = read_checkpoint(base_checkpoint)
    check_config(base, model.cfg, "control model")
    state = base.ema_state or base.model_state
    load_state(model.base, state, base_checkpoint, prefix="base.")
    if model.control is not None and model.cfg.control_init == "copy":
        model.init_control_from_base()
    log.info("control stage starts from base %s (step %d)", base_checkpoint, base.step)


__all__ = ["TrainConfig", "TrainResult", "train", "train_step", "corpus_hash", "EMA", "STAGE_LR", "STAGE_STEPS"]

"""``ssomotion train``: train the base denoiser, then the control branch (with the base)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the motion diffusion model (base, then control)",
                       description="Train the base denoiser on motion clips, then the control branch "
                                   "(scene, direction and joint hints) jointly with the base.")
    stages = p.add_subparsers(dest="stage", metavar="STAGE", required=True)
    base = stages.add_parser("base", help="the base MDM (action + masked joint hints)")
    base.add_argument("--preset", choices=("small", "paper"), default=None,
                      help="paper: latent 512, ff 1024, 8 layers; small (default): latent 256, ff 512, 4 layers; "
                           "a resumed run keeps its own")
    _common(base)
    ctrl = stages.add_parser("control", help="the control branch, trained jointly with a trained base")
    ctrl.add_argument("--base", type=Path, required=True, metavar="CKPT", help="the base checkpoint to start from")
    ctrl.add_argument("--control-init", choices=("copy", "random"), default="copy",
                      help="copy: the control stack starts as a copy of the base (ControlNet); random: fresh (official)")
    _common(ctrl)
    exp = stages.add_parser("export", help="inference-only copy of a checkpoint (EMA weights, no optimizer state)")
    exp.add_argument("checkpoint", type=Path, metavar="CKPT")
    exp.add_argument("-o", "--out", type=Path, required=True, metavar="OUT")
    exp.set_defaults(func=run_export)
    plot = stages.add_parser("plot", help="loss curves of runs (their losses.csv) as a PNG")
    plot.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="a run folder or a losses.csv (step,loss,running)")
    plot.add_argument("-o", "--out", type=Path, required=True, metavar="PNG")
    plot.set_defaults(func=run_plot)
    p.set_defaults(func=run)


def run_export(args: argparse.Namespace) -> int:
    from ssomotion.model.checkpoint import export_checkpoint, read_checkpoint

    out = export_checkpoint(args.checkpoint, args.out)
    ck = read_checkpoint(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB; {ck.stage} step {ck.step}, {ck.train.get('weights')} weights)")
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from ssomotion.train.curves import plot_losses, read_losses

    curves = {(r.name if r.is_dir() else r.parent.name): read_losses(r / "losses.csv" if r.is_dir() else r) for r in args.runs}
    out = plot_losses(curves, args.out)
    print(f"wrote {out} ({', '.join(f'{k}: {len(v[0])} steps' for k, v in curves.items())})")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    """Options of both stages (steps and lr default to the stage's official values)."""
    p.add_argument("--corpus", required=True, metavar="DIR", help="corpus folder, or synthetic[:N] for a smoke run")
    p.add_argument("-o", "--out", type=Path, help="run folder for checkpoints (default out/train_STAGE)")
    p.add_argument("--steps", type=int, default=None, help="total optimisation steps (official: base 600k, control 400k)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=None, help="learning rate (official: base 1e-4, control 1e-5)")
    p.add_argument("--weight-decay", type=float, default=0.0)
    p.add_argument("--grad-clip", type=float, default=1.0, help="max gradient norm (0 = off)")
    p.add_argument("--ema", type=float, default=None, metavar="DECAY", help="keep an EMA of the weights (e.g. 0.9999)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-every", type=int, default=1000, metavar="N", help="write OUT/last.pt every N steps")
    p.add_argument("--keep-every", type=int, default=None, metavar="N", help="also keep OUT/step_N.pt every N steps")
    p.add_argument("--resume", nargs="?", const="auto", default=None, metavar="CKPT",
                   help="continue a run (default: OUT/last.pt)")
    p.add_argument("--lambda-vel", type=float, default=1.0, help="weight of the joint-velocity loss")
    p.add_argument("--lambda-foot", type=float, default=0.0,
                   help="weight of MDM's foot-contact loss (planted feet of the data stay planted; default 0, as the paper)")
    p.add_argument("--table", type=Path, default=None, help="label table (default: the shipped MiniLM table)")
    p.add_argument("--smplx", type=Path, default=None, help="SMPL-X folder (default: $SSOMOTION_SMPLX_DIR, else the mannequin)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", type=int, default=0, help="data loader worker processes")
    p.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ssomotion.body.model import BodyModel
    from ssomotion.errors import InputFileError
    from ssomotion.model.config import DiffusionConfig, ModelConfig
    from ssomotion.semantics.table import default_table, load_table
    from ssomotion.train.corpus import open_corpus
    from ssomotion.train.loop import TrainConfig, train

    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    out = args.out or Path("out") / f"train_{args.stage}"
    resume = None
    if args.resume:
        resume = out / "last.pt" if args.resume == "auto" else Path(args.resume)
        if not resume.is_file():
            raise InputFileError(resume, "nothing to resume: no such checkpoint")
    cfg = TrainConfig(
        stage=args.stage, steps=args.steps, batch_size=args.batch_size, lr=args.lr, weight_decay=args.weight_decay,
        grad_clip=args.grad_clip or None, ema_decay=args.ema, seed=args.seed, save_every=args.save_every,
        keep_every=args.keep_every, num_workers=args.workers, device=args.device,
    )  # fmt: skip
    table = load_table(args.table) if args.table else default_table()
    body = BodyModel(args.smplx).to(args.device)
    dataset = open_corpus(args.corpus, args.stage, seed=args.seed, body=body)
    if args.stage == "base":
        preset = args.preset or (None if resume else "small")
        model_cfg = preset and ModelConfig.from_preset(preset, table_dim=table.dim, num_classes=len(table))
    else:
        from ssomotion.model.checkpoint import read_checkpoint
        from ssomotion.model.config import replace

        base_cfg = read_checkpoint(args.base).model_cfg
        model_cfg = replace(base_cfg, control=True, control_init=args.control_init, table_dim=table.dim, num_classes=len(table))
    print(f"training {args.stage} ({model_cfg.preset if model_cfg else 'resumed'} preset) on {len(dataset)} clips; body: {body.describe()}; checkpoints in {out}")
    result = train(
        dataset, out, cfg, table, body, model_cfg=model_cfg, diffusion_cfg=DiffusionConfig(lambda_vel=args.lambda_vel, lambda_foot=args.lambda_foot),
        base_checkpoint=args.base if args.stage == "control" else None, resume=resume,
        corpus_dir=None if str(args.corpus).startswith("synthetic") else args.corpus, progress=not args.quiet,
    )  # fmt: skip
    state = "interrupted" if result.interrupted else "done"
    print(f"{state} at step {result.step}, loss {result.loss:.4f}; wrote {result.checkpoint}")
    return 130 if result.interrupted else 0

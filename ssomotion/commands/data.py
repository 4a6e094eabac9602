"""``ssomotion data``: build the training corpora (``build``), summarise one (``info``),
read one motion file (``inspect``)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("data", help="build and inspect the motion corpora",
                       description="Motion data tools. Run 'ssomotion data ACTION --help' for an action's options.")
    actions = p.add_subparsers(dest="data_command", metavar="ACTION")
    _register_build(actions)
    _register_info(actions)
    _register_inspect(actions)
    _register_preview(actions)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


# --------------------------------------------------------------------------- build
def _register_build(actions: argparse._SubParsersAction) -> None:
    b = actions.add_parser(
        "build", help="build the base and scene-paired corpora",
        description="Read every motion source, retarget skeletal capture onto the body model, cut 30-frame windows "
                    "(base: stride 15 with mirrored copies; scene-paired: stride 5 in procedural rooms) and write "
                    "shards plus manifest.json into DIR. Without source options it uses the capture data shipped in "
                    "../shared/data/mocap ($SSOMOTION_SHARED) and synthetic motions. Bad input files are reported at "
                    "the end and skipped.",
    )  # fmt: skip
    b.add_argument("--out", type=Path, required=True, metavar="DIR", help="corpus folder to write")
    b.add_argument("--amass", type=Path, metavar="PATH", help="AMASS SMPL-X G folder (or one .npz); needs --babel labels")
    b.add_argument("--babel", type=Path, action="append", default=[], metavar="PATH", help="BABEL JSON (repeatable)")
    b.add_argument("--humanise", type=Path, metavar="PATH", help="HUMANISE folder (anno.pkl + motion.pkl files)")
    b.add_argument("--bvh", type=Path, nargs="+", metavar="PATH", help="BVH files (default: the shipped CMU clips)")
    b.add_argument("--deepmimic", type=Path, metavar="PATH", help="DeepMimic folder (default: the shipped clips)")
    b.add_argument("--no-shipped", action="store_true", help="do not read the shipped capture data by default")
    b.add_argument("--synthetic", type=int, default=200, metavar="N", help="procedural clips (default 200)")
    b.add_argument("--paired", type=int, default=2000, metavar="N", help="scene-paired windows (default 2000)")
    b.add_argument("--seed", type=int, default=0, help="seed of the synthetic motions and episodes")
    b.add_argument("--strict", action="store_true", help="exit with code 2 when any input was bad")
    b.add_argument("--model", type=Path, metavar="PATH", help="SMPL-X model folder/file (default: $SSOMOTION_SMPLX_DIR or the mannequin)")
    b.add_argument("--quiet", action="store_true", help="no progress bars")
    b.set_defaults(func=run_build)


def run_build(args: argparse.Namespace) -> int:
    from ssomotion.body.model import BodyModel
    from ssomotion.data.corpus import BuildConfig, build_corpus, summary_table
    from ssomotion.errors import ValueRangeError

    if args.synthetic < 0 or args.paired < 0:
        raise ValueRangeError("--synthetic and --paired must be >= 0")
    body_model = BodyModel(args.model) if args.model else None
    cfg = BuildConfig(out=args.out, amass=args.amass, babel=list(args.babel), humanise=args.humanise, bvh=args.bvh,
                      deepmimic=args.deepmimic, synthetic=args.synthetic, paired=args.paired, seed=args.seed,
                      use_shipped=not args.no_shipped, progress=not args.quiet)  # fmt: skip
    result = build_corpus(cfg, body_model)
    m = result.manifest
    print(summary_table(m))
    print(f"body model: {m['body_model']}")
    print(f"corpus hash: {m['hashes']['corpus'][:16]}  ({result.seconds:.1f} s)  -> {Path(args.out) / 'manifest.json'}")
    if result.issues.lines:
        print(f"{len(result.issues)} input problem(s), skipped:")
        for line in result.issues:
            print(f"  {line}")
        return 2 if args.strict else 0
    return 0


# --------------------------------------------------------------------------- info
def _register_info(actions: argparse._SubParsersAction) -> None:
    i = actions.add_parser("info", help="summarise a built corpus", description="Print the counts of a corpus folder.")
    i.add_argument("corpus", type=Path, metavar="DIR")
    i.set_defaults(func=run_info)


def run_info(args: argparse.Namespace) -> int:
    from ssomotion.data.corpus import summary_table
    from ssomotion.data.dataset import read_manifest

    m = read_manifest(args.corpus)
    print(summary_table(m))
    print(f"body model: {m['body_model']}; corpus hash {m['hashes']['corpus'][:16]}; {len(m['bad_inputs'])} bad input(s)")
    return 0


# --------------------------------------------------------------------------- inspect
def _register_inspect(actions: argparse._SubParsersAction) -> None:
    i = actions.add_parser("inspect", help="read one motion file and summarise it",
                           description="Read a BVH, DeepMimic, AMASS (.npz) or HUMANISE (motion.pkl) file, retargeted "
                                       "onto the body model when skeletal; errors are one line, exit code 2.")
    i.add_argument("file", type=Path)
    i.add_argument("--format", choices=("auto", "bvh", "deepmimic", "amass", "humanise"), default="auto")
    i.add_argument("--model", type=Path, metavar="PATH", help="SMPL-X model folder/file")
    i.set_defaults(func=run_inspect)


def run_inspect(args: argparse.Namespace) -> int:
    from ssomotion.body.model import BodyModel, default_body_model
    from ssomotion.errors import InputFileError

    path = args.file
    if not path.exists():
        raise InputFileError(path, "no such file")
    fmt = args.format
    if fmt == "auto":
        suffix = path.suffix.lower()
        fmt = {".bvh": "bvh", ".txt": "deepmimic", ".json": "deepmimic", ".npz": "amass", ".pkl": "humanise"}.get(suffix)
        if fmt is None:
            raise InputFileError(path, "unknown motion file type (expected .bvh, .txt/.json DeepMimic, .npz AMASS, .pkl HUMANISE)")
    model = BodyModel(args.model) if args.model else default_body_model()
    if fmt == "bvh":
        from ssomotion.data.readers.bvh import read_bvh_motion

        motions = [read_bvh_motion(path, model)]
    elif fmt == "deepmimic":
        from ssomotion.data.readers.deepmimic import read_deepmimic_motions

        motions = read_deepmimic_motions(path, model)
    elif fmt == "amass":
        from ssomotion.data.readers.amass import read_amass

        motions = [read_amass(path, model)]
    else:
        from ssomotion.body.motion import Motion
        from ssomotion.data.readers.humanise import FPS, keep_mean_shape, read_humanise_motion

        hm = read_humanise_motion(path)
        motions = [Motion(keep_mean_shape(hm.params, hm.betas, model), fps=FPS, source=f"humanise:{path.name}")]
    for m in motions:
        j = m.joints(model)
        travel = float(((j[-1, 0, :2] - j[0, 0, :2]) ** 2).sum() ** 0.5)
        print(f"{path}: {len(m)} frames at {m.fps:g} fps ({m.duration:.2f} s), pelvis travel {travel:.2f} m; {model.describe()}")
    return 0


# --------------------------------------------------------------------------- preview
def _register_preview(actions: argparse._SubParsersAction) -> None:
    v = actions.add_parser("preview", help="render a strip of retargeted or synthetic motion frames (PNG)",
                           description="Off-screen pyvista render (needs an X display or Xvfb: scripts/with-display.sh).")
    v.add_argument("which", choices=("retarget", "synthetic"))
    v.add_argument("--out", type=Path, required=True, metavar="PNG")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--model", type=Path, metavar="PATH", help="SMPL-X model folder/file")
    v.set_defaults(func=run_preview)


def run_preview(args: argparse.Namespace) -> int:
    from ssomotion.body.model import BodyModel, default_body_model
    from ssomotion.data.corpus import default_mocap
    from ssomotion.data.preview import render_strip, retarget_rows, synthetic_rows
    from ssomotion.errors import InputFileError

    model = BodyModel(args.model) if args.model else default_body_model()
    if args.which == "retarget":
        mocap = default_mocap()
        if not mocap.is_dir():
            raise InputFileError(mocap, "no shipped capture data here (set $SSOMOTION_SHARED)")
        rows = retarget_rows(model, mocap)
    else:
        rows = synthetic_rows(model, args.seed)
    render_strip(rows, args.out, model, caption=model.describe())
    print(f"wrote {args.out}")
    return 0

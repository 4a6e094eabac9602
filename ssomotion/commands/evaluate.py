"""``ssomotion evaluate``: the benchmarks (locomotion, sit / lie, prediction) -> a report;
``--workers N`` runs the episodes in N processes, ``--shard I/N`` one share of them, and
``ssomotion evaluate merge`` joins the shards into the report one run gives."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

MERGE = "merge"
GATES = "gates"
BENCHMARK_CHOICES = "locomotion | interaction | prediction | all | gates | merge"
MERGE_USAGE = "ssomotion evaluate merge SHARD_DIR [SHARD_DIR ...] -o OUT [--quiet]"
MERGE_DESCRIPTION = (
    "Join the shard folders of one sharded run (`ssomotion evaluate BENCHMARK --shard I/N -o DIR`, one per I = 0 .. N-1) "
    "into the results.json, results.md, samples.json and plots that the unsharded run gives, number for number. "
    "Refuses shards of different runs (checkpoint, samples, steps, seed, ablations, benchmark version or episodes "
    "differ), a missing shard and a shard given twice. Needs no checkpoint.")
#: Options of a benchmark run that merge does not take: (dest, flag).
RUN_ONLY = (("checkpoint", "--checkpoint"), ("smplx_dir", "--body-model"), ("samples", "--samples"), ("report", "--report"),
            ("episodes", "--episodes"), ("ablations", "--ablations"), ("steps", "--steps"),
            ("extra_rounds", "--extra-rounds"), ("corpus", "--corpus"), ("cache_dir", "--cache-dir"),
            ("benchmark_dir", "--benchmark-dir"),
            ("seed", "--seed"), ("workers", "--workers"), ("shard", "--shard"), ("rooms", "--rooms"),
            ("prox_rooms", "--prox-rooms"), ("whole_motion", "--whole-motion"),
            ("scene", "--scene"), ("scene_format", "--scene-format"), ("pairs", "--pairs"))


class _Help(argparse.Action):
    """``-h``: the merge help after ``merge``, else the whole command's."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        if getattr(namespace, "benchmark", None) == MERGE:
            merge_parser().print_help()
        else:
            parser.print_help()
        parser.exit()


def merge_parser() -> argparse.ArgumentParser:
    """The help of ``ssomotion evaluate merge`` (parsed by the evaluate parser itself)."""
    p = argparse.ArgumentParser(prog="ssomotion evaluate merge", usage=MERGE_USAGE, description=MERGE_DESCRIPTION)
    p.add_argument("shards", nargs="+", metavar="SHARD_DIR", help="a shard folder (holds shard.json)")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="run the benchmarks and write results.json / results.md / plots", add_help=False,
                       usage="ssomotion evaluate {locomotion,interaction,prediction,all} [options] -o OUT\n"
                             f"       {MERGE_USAGE}",
                       description="Roll the model out on every episode of BENCHMARK (locomotion, interaction = sit and "
                                   "lie, prediction, or all), score the samples with the official metrics, aggregate them "
                                   "per episode and write results.json, results.md, samples.json and plots into --out. "
                                   "With --shard I/N, run only the episodes of every N-th scene from the I-th and "
                                   "write their per-episode records (shard.json) instead; `ssomotion evaluate merge` "
                                   "joins the N shard folders into the report of the whole run.",
                       epilog=f"merge: {MERGE_USAGE} (see `ssomotion evaluate merge --help`)")
    p.add_argument("-h", "--help", action=_Help, help="show this help message and exit")
    p.add_argument("benchmark", help=BENCHMARK_CHOICES)
    p.add_argument("shards", nargs="*", metavar="SHARD_DIR", help="merge only: the shard folders")
    p.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped small model)")
    p.add_argument("--body-model", "--smplx-dir", dest="smplx_dir",
                   help="licensed SMPL-X folder (default: the checkpoint's body, the built-in mannequin)")
    p.add_argument("--samples", type=int, default=10, help="samples per episode (official: 10)")
    p.add_argument("--report", default="both",
                   help="mean (every sample, DIMOS) | best (best sample per episode, SSOMotion scripts) | both (default)")
    p.add_argument("--episodes", type=int, metavar="N", help="only the first N episodes of each benchmark (smoke runs)")
    p.add_argument("--ablations", action="store_true",
                   help="also: base model alone, no semantic maps, no guidance, straight-line baseline")
    p.add_argument("--steps", type=int, default=None, help="denoising steps per round (default 50)")
    p.add_argument("--extra-rounds", type=int, default=None,
                   help="rounds a task may run beyond its planned duration before it times out")
    p.add_argument("--corpus", type=Path, help="corpus folder for the prediction benchmark (its test split; default: "
                                               "the built-in corpus, built once into the cache folder)")
    p.add_argument("--cache-dir", type=Path, metavar="DIR",
                   help="where the built-in corpus is built and kept (default: $SSOMOTION_CACHE/corpus, else "
                        "~/.cache/ssomotion/corpus)")
    p.add_argument("--benchmark-dir", type=Path, help="read the episode lists (<task>.json) from here instead of "
                                                       "generating the procedural benchmark")
    p.add_argument("--scene", type=Path, metavar="SCENE",
                   help="evaluate on this scene file instead (PROX, PROX-E, Replica folder, any mesh): walks between "
                        "points of its walkable map, sits / lie-downs on the seats and beds it annotates or its SSO has "
                        "(locomotion | interaction | all without prediction)")
    p.add_argument("--scene-format", default="auto", help="the scene's loader format (default: detected)")
    p.add_argument("--pairs", type=int, default=10, metavar="N", help="--scene only: walks to draw (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seeds the samples (the episodes are the benchmark's own)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="run the episodes in N worker processes (each loads the checkpoint once; one torch thread "
                        "each); the results are the same as with 1 (default), bit for bit")
    p.add_argument("--shard", metavar="I/N",
                   help="run only the episodes of every N-th scene from the I-th (a scene's episodes are rolled out "
                        "together) and write OUT/shard.json (per-episode records) "
                        "for `ssomotion evaluate merge`")
    p.add_argument("--rooms", type=int, default=16, metavar="N",
                   help="gates only: seeded cluttered rooms besides the demo room and the 5 single-object rooms "
                        "(default 16; a walk, up to 3 sits from the front, side and back, and a lie-down in each)")
    p.add_argument("--prox-rooms", type=int, default=8, metavar="N",
                   help="gates only: cluttered rooms written to PROX PLY with per-vertex labels only (seats found in "
                        "the SSO) and loaded back (default 8; written under OUT/gate_rooms)")
    p.add_argument("--whole-motion", action="store_true",
                   help="also score every walk / sit / lie sample in every frame (penetration of furniture and floor, "
                        "pelvis speed and acceleration, timeouts, final facing and seat); the gates always do")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run, _defaults={dest: p.get_default(dest) for dest, _ in RUN_ONLY}, trailing_positionals="shards")


def run(args: argparse.Namespace) -> int:
    from ssomotion.errors import SSOMotionError

    if args.benchmark == MERGE:
        return run_merge(args)
    if args.shards:
        raise SSOMotionError(f"unexpected argument(s) {' '.join(args.shards)}: SHARD_DIR folders are for "
                             f"`{MERGE_USAGE}`")
    return run_benchmark(args)


def run_benchmark(args: argparse.Namespace) -> int:
    from ssomotion.errors import ValueRangeError
    from ssomotion.evaluation.benchmarks import benchmark_sets, open_test_corpus, tasks_of, with_corpus
    from ssomotion.evaluation.jobs import episode_items
    from ssomotion.evaluation.records import assemble, check_out
    from ssomotion.evaluation.runner import run_records
    from ssomotion.evaluation.systems import EvalConfig, ModelInfo

    gates = args.benchmark == GATES
    tasks = ("locomotion", "sit", "lie") if gates else tasks_of(args.benchmark)
    if args.scene is not None:
        if gates:
            raise ValueRangeError("--scene: the gates run on their own rooms; give locomotion, interaction or all")
        if args.pairs < 1:
            raise ValueRangeError(f"--pairs must be >= 1, got {args.pairs}")
        tasks = tuple(t for t in tasks if t != "prediction")  # a scene file has no held-out motion windows
        if not tasks:
            raise ValueRangeError("--scene: prediction runs on a corpus (--corpus), not on a scene file")
    if gates:
        if args.rooms < 0 or args.prox_rooms < 0:
            raise ValueRangeError(f"--rooms and --prox-rooms must be >= 0, got {args.rooms}, {args.prox_rooms}")
        args.report = "mean"  # the gates read every sample
    shard = None
    if args.shard is not None:
        from ssomotion.evaluation.shards import parse_shard

        shard = parse_shard(args.shard)
    if args.workers < 1:
        raise ValueRangeError(f"--workers must be >= 1, got {args.workers}")
    config = EvalConfig(tasks=tasks, samples=args.samples, report=args.report, episodes=args.episodes,
                        ablations=args.ablations, seed=args.seed, corpus=args.corpus, benchmark_dir=args.benchmark_dir,
                        rollout=_rollout_config(args), progress=not args.quiet,
                        whole_motion=gates or args.whole_motion)
    check_out(args.out)
    if not gates and args.scene is None:
        config = with_corpus(config, args.cache_dir, progress=not args.quiet)
    from ssomotion.synthesis.api import Synthesizer

    corpus = open_test_corpus(config.corpus) if "prediction" in config.tasks and config.corpus is not None else None
    synth = Synthesizer(args.checkpoint, args.smplx_dir)
    print(f"model: {synth.describe()}")
    if gates:
        from ssomotion.evaluation.gates import gate_episodes
        from ssomotion.evaluation.benchmarks import first_episodes

        sets = {t: first_episodes(s, args.episodes)
                for t, s in gate_episodes(args.rooms, args.prox_rooms, args.out / "gate_rooms").items()}
    elif args.scene is not None:
        from ssomotion.evaluation.benchmarks import scene_sets

        sets = scene_sets(args.scene, tasks, args.scene_format, args.pairs, args.seed, args.episodes)
    else:
        sets = benchmark_sets(config, corpus)
    items = episode_items(sets) if shard is None else shard.items(episode_items(sets))
    print("episodes: " + ", ".join(f"{t} {len(s.episodes)}" for t, s in sets.items())
          + (f"; shard {shard}: {len(items)} of them" if shard is not None else "")
          + f"; systems: {', '.join(s.name for s in config.systems)}; {config.samples} sample(s) each"
          + (f"; {args.workers} workers" if args.workers > 1 else ""))
    records, evaluation = run_records(synth, config, items, args.workers, corpus)
    info = ModelInfo.of(synth)
    if shard is not None:
        from ssomotion.evaluation.shards import shard_json, write_shard

        path = write_shard(args.out, shard_json(args.benchmark, config, info, sets, shard, records))
        skipped = sum(r.skipped is not None for r in records)
        print(f"wrote {path} (shard {shard}: {len(records)} episode(s){f', {skipped} skipped' if skipped else ''}); "
              f"join the shards with `ssomotion evaluate merge`")
        return 0
    result = assemble(config, info, sets, records)
    result.scenes = evaluation.scenes if evaluation is not None else None
    _write(result, args.out)
    if gates:
        return _write_gates(result, args.out, args)
    return 0


def _write_gates(result, out: Path, args: argparse.Namespace) -> int:
    """Score every sample of the full model against the gates; write gates.json / gates.md."""
    from ssomotion.evaluation.gates import GATE_SINGLE, check_gates, gates_markdown
    from ssomotion.evaluation.systems import FULL_MODEL
    from ssomotion.io import save_json, save_text

    samples = {task: logs[FULL_MODEL.name].metrics for task, logs in result.logs.items() if FULL_MODEL.name in logs}
    rows = check_gates(samples)
    n_rooms = 1 + args.rooms + len(GATE_SINGLE) + args.prox_rooms
    counts = ", ".join(f"{len(s.episodes)} {t}" for t, s in result.episode_sets.items())
    md = gates_markdown(rows, f"## Synthesis gates: {n_rooms} rooms (demo, {args.rooms} cluttered, {len(GATE_SINGLE)} "
                              f"single-object, {args.prox_rooms} PROX files with labels only); {counts} episodes, "
                              f"{args.samples} sample(s) each; every sample, every frame")
    save_json(out / "gates.json", {"rooms": n_rooms, "episodes": {t: len(s.episodes) for t, s in result.episode_sets.items()},
                                   "samples": args.samples, "gates": rows,
                                   "passed": all(r["passed"] is not False for r in rows)})
    save_text(out / "gates.md", md)
    print(md, end="")
    failed = [f"{r['task']} {r['metric']}" for r in rows if r["passed"] is False]
    print("all gates pass" if not failed else f"gates not met: {', '.join(failed)}")
    return 0 if not failed else 1


def run_merge(args: argparse.Namespace) -> int:
    from ssomotion.errors import SSOMotionError
    from ssomotion.evaluation.records import check_out
    from ssomotion.evaluation.shards import merge_shards

    given = [flag for dest, flag in RUN_ONLY if getattr(args, dest) != args._defaults[dest]]
    if given:
        raise SSOMotionError(f"merge takes the settings from its shards, not {', '.join(given)}: {MERGE_USAGE}")
    if not args.shards:
        raise SSOMotionError(f"merge needs the shard folders: {MERGE_USAGE}")
    check_out(args.out)
    result = merge_shards(args.shards)
    print(f"merged {len(args.shards)} shard(s): " + ", ".join(f"{t} {len(s.episodes)}" for t, s in result.episode_sets.items())
          + " episode(s)")
    _write(result, args.out)
    return 0


def _write(result, out: Path) -> None:
    from ssomotion.evaluation.reference import TASK_METRICS
    from ssomotion.evaluation.records import write_outputs

    files = write_outputs(result, out)
    for task in result.episode_sets:
        row = result.results[task]
        print(f"{task} ({result.results['aggregation'][task]}): "
              + ", ".join(f"{k} {row[k]:.3f}" for k in TASK_METRICS[task] if row.get(k) is not None))
    print(f"wrote {files['json']}, {files['md']}, {files['samples'].name} and {len(files['plots'])} plot(s)")
    sys.stdout.flush()


def _rollout_config(args: argparse.Namespace):
    from ssomotion.synthesis.rollout import RolloutConfig

    given = {k: v for k, v in (("steps", args.steps), ("extra_rounds", args.extra_rounds)) if v is not None}
    return RolloutConfig(**given)

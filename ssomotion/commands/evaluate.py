"""``ssomotion evaluate``: the benchmarks (locomotion, sit / lie, prediction) -> a report."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="run the benchmarks and write results.json / results.md / plots",
                       description="Roll the model out on every episode of BENCHMARK (locomotion, interaction = sit and "
                                   "lie, prediction, or all), score the samples with the official metrics, aggregate them "
                                   "per episode and write results.json, results.md, samples.json and plots into --out.")
    p.add_argument("benchmark", help="locomotion | interaction | prediction | all")
    p.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped small model)")
    p.add_argument("--smplx-dir", help="licensed SMPL-X folder (default: the checkpoint's body, the built-in mannequin)")
    p.add_argument("--samples", type=int, default=10, help="samples per episode (official: 10)")
    p.add_argument("--report", default="both",
                   help="mean (every sample, DIMOS) | best (best sample per episode, SSOMotion scripts) | both (default)")
    p.add_argument("--episodes", type=int, metavar="N", help="only the first N episodes of each benchmark (smoke runs)")
    p.add_argument("--ablations", action="store_true",
                   help="also: base model alone, no semantic maps, no guidance, straight-line baseline")
    p.add_argument("--steps", type=int, default=None, help="denoising steps per round (default 50)")
    p.add_argument("--extra-rounds", type=int, default=None,
                   help="rounds a task may run beyond its planned duration before it times out")
    p.add_argument("--corpus", type=Path, help="corpus folder for the prediction benchmark (its test split)")
    p.add_argument("--benchmark-dir", type=Path, help="read the episode lists (<task>.json) from here instead of "
                                                       "generating the procedural benchmark")
    p.add_argument("--seed", type=int, default=0, help="seeds the samples (the episodes are the benchmark's own)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ssomotion.evaluation.reference import TASK_METRICS
    from ssomotion.evaluation.runner import (EvalConfig, benchmark_sets, check_out, evaluate, open_test_corpus, tasks_of,
                                             write_outputs)
    from ssomotion.synthesis.api import Synthesizer

    config = EvalConfig(tasks=tasks_of(args.benchmark), samples=args.samples, report=args.report, episodes=args.episodes,
                        ablations=args.ablations, seed=args.seed, corpus=args.corpus, benchmark_dir=args.benchmark_dir,
                        rollout=_rollout_config(args), progress=not args.quiet)
    check_out(args.out)
    corpus = open_test_corpus(args.corpus) if "prediction" in config.tasks and args.corpus is not None else None
    synth = Synthesizer(args.checkpoint, args.smplx_dir)
    print(f"model: {synth.describe()}")
    sets = benchmark_sets(config, corpus)
    print("episodes: " + ", ".join(f"{t} {len(s.episodes)}" for t, s in sets.items())
          + f"; systems: {', '.join(s.name for s in config.systems)}; {config.samples} sample(s) each")
    result = evaluate(synth, config, sets, corpus)
    files = write_outputs(result, args.out)
    for task in sets:
        row = result.results[task]
        print(f"{task} ({result.results['aggregation'][task]}): "
              + ", ".join(f"{k} {row[k]:.3f}" for k in TASK_METRICS[task] if row.get(k) is not None))
    print(f"wrote {files['json']}, {files['md']}, {files['samples'].name} and {len(files['plots'])} plot(s)")
    return 0



def _rollout_config(args: argparse.Namespace):
    from ssomotion.synthesis.rollout import RolloutConfig

    given = {k: v for k, v in (("steps", args.steps), ("extra_rounds", args.extra_rounds)) if v is not None}
    return RolloutConfig(**given)

"""Evaluation: the benchmark metrics (DIMOS / SSOMotion formulas), benchmark episodes, the
paper's reference numbers, the benchmark runs and the report writers.

* :mod:`~ssomotion.evaluation.metrics` — pure metric functions and the ``mean`` / ``best``
  aggregations;
* :mod:`~ssomotion.evaluation.object_sdf` — the interaction object's own signed distance;
* :mod:`~ssomotion.evaluation.scenes` — the episodes' scene recipes and what the samplers
  read from a scene (floor, anchors, seats found in an SSO);
* :mod:`~ssomotion.evaluation.walkability` — walkable floor for drawing episodes;
* :mod:`~ssomotion.evaluation.episodes` — seeded, versioned episode lists (JSON) and their
  samplers;
* :mod:`~ssomotion.evaluation.reference` — the paper's tables, quoted;
* :mod:`~ssomotion.evaluation.runner` — benchmark runs (the entry point), with
  :mod:`~ssomotion.evaluation.systems` (systems, settings, seeds),
  :mod:`~ssomotion.evaluation.benchmarks` (the episode sets of a run),
  :mod:`~ssomotion.evaluation.jobs` (one episode's job), :mod:`~ssomotion.evaluation.scoring`
  (a sample's metrics) and :mod:`~ssomotion.evaluation.records` (episode records,
  aggregation, the outputs);
* :mod:`~ssomotion.evaluation.parallel` — episodes in worker processes (``--workers``);
* :mod:`~ssomotion.evaluation.shards` — ``--shard I/N`` runs and ``evaluate merge``;
* :mod:`~ssomotion.evaluation.report` — ``results.json`` / ``results.md`` / plots (imports
  matplotlib, so it is not imported here).

Names are imported lazily (PEP 562): a worker process that imports
:mod:`~ssomotion.evaluation.parallel` does not pay for the rest until it needs it.
"""

from __future__ import annotations

from ssomotion.lazy import lazy_exports

_EXPORTS = {
    "BENCHMARK_VERSION": "episodes", "EpisodeSet": "episodes", "InteractionEpisode": "episodes",
    "LocomotionEpisode": "episodes", "PredictionEpisode": "episodes", "SceneSpec": "scenes",
    "benchmark_episodes": "episodes", "interaction_episodes": "episodes", "load_benchmark": "episodes",
    "locomotion_episodes": "episodes", "prediction_episodes": "episodes", "save_benchmark": "episodes",
    "scene_episodes": "episodes",
    "AGGREGATIONS": "metrics", "SELECTIONS": "metrics", "MetricConfig": "metrics", "aggregate": "metrics",
    "contact_score": "metrics", "interaction_metrics": "metrics", "locomotion_metrics": "metrics",
    "prediction_metrics": "metrics",
    "ObjectSDF": "object_sdf", "ObjectSDFCache": "object_sdf",
    "PAPER_NOTE": "reference", "PAPER_ROWS": "reference", "TASK_METRICS": "reference",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

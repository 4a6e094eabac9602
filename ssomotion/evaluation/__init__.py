"""Evaluation: the benchmark metrics (DIMOS / SSOMotion formulas), benchmark episodes, the
paper's reference numbers, and the report writers.

* :mod:`~ssomotion.evaluation.metrics` — pure metric functions and the ``mean`` / ``best``
  aggregations;
* :mod:`~ssomotion.evaluation.object_sdf` — the interaction object's own signed distance;
* :mod:`~ssomotion.evaluation.episodes` — seeded, versioned episode lists (JSON);
* :mod:`~ssomotion.evaluation.reference` — the paper's tables, quoted;
* :mod:`~ssomotion.evaluation.report` — ``results.json`` / ``results.md`` / plots (imports
  matplotlib, so it is not imported here).
"""

from ssomotion.evaluation.episodes import (
    BENCHMARK_VERSION,
    EpisodeSet,
    InteractionEpisode,
    LocomotionEpisode,
    PredictionEpisode,
    SceneSpec,
    benchmark_episodes,
    interaction_episodes,
    load_benchmark,
    locomotion_episodes,
    prediction_episodes,
    save_benchmark,
    scene_episodes,
)
from ssomotion.evaluation.metrics import (
    AGGREGATIONS,
    SELECTIONS,
    MetricConfig,
    aggregate,
    contact_score,
    interaction_metrics,
    locomotion_metrics,
    prediction_metrics,
)
from ssomotion.evaluation.object_sdf import ObjectSDF, ObjectSDFCache
from ssomotion.evaluation.reference import PAPER_NOTE, PAPER_ROWS, TASK_METRICS

__all__ = [
    "AGGREGATIONS", "BENCHMARK_VERSION", "EpisodeSet", "InteractionEpisode", "LocomotionEpisode", "MetricConfig",
    "ObjectSDF", "ObjectSDFCache", "PAPER_NOTE", "PAPER_ROWS", "PredictionEpisode", "SELECTIONS", "SceneSpec",
    "TASK_METRICS", "aggregate", "benchmark_episodes", "contact_score", "interaction_episodes", "interaction_metrics",
    "load_benchmark", "locomotion_episodes", "locomotion_metrics", "prediction_episodes", "prediction_metrics",
    "save_benchmark", "scene_episodes",
]

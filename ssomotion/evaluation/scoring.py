"""One sample and its score: a synthesised motion (:class:`Sample`: ``params (T, 69)`` and
what the rollout said of it, its timeouts and per-frame actions) is posed by the body model
(:func:`posed`: ``(T, 55, 3)`` joints and ``(T, V, 3)`` vertices, float64) and scored with
the official metrics of its task: :func:`score_locomotion` (on the walkable map
:data:`METRIC_MAP`), :func:`score_interaction` (against the object's own SDF, queried inside
its box only, :class:`InsideBounds`) and :func:`score_prediction` (against the window's
frames), with the whole-motion figures (:data:`Figures`) beside them when asked for, giving
a :class:`Scored` (the metrics and the pelvis path ``(T, 2)``, metres, for the locomotion
maps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
import torch

from ssomotion.evaluation.metrics import MetricConfig, interaction_metrics, locomotion_metrics, prediction_metrics
from ssomotion.evaluation.object_sdf import ObjectSDF
from ssomotion.evaluation.whole_motion import SampleInfo


#: Agent radius name of the walkable map the locomotion penetration metric uses.
METRIC_MAP = "tight"


def posed(body, params: np.ndarray, chunk: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """``(T, 55, 3)`` joints and ``(T, V, 3)`` vertices of ``params (T, 69)``, float64."""
    joints, verts = [], []
    with torch.no_grad():
        for s in range(0, len(params), chunk):
            out = body(torch.as_tensor(np.asarray(params[s : s + chunk], np.float32)))
            joints.append(out.joints.cpu().numpy())
            verts.append(out.vertices.cpu().numpy())
    return np.concatenate(joints).astype(np.float64), np.concatenate(verts).astype(np.float64)


@dataclass(frozen=True)
class Sample:
    """One synthesised motion ``params (T, 69)`` and what the rollout said of it."""

    params: np.ndarray
    info: SampleInfo = SampleInfo()


#: ``figures(joints (T, 55, 3), vertices (T, V, 3), info) -> {name: value}``: the
#: whole-motion figures of a sample (:mod:`ssomotion.evaluation.whole_motion`), or None.
Figures = Callable[[np.ndarray, np.ndarray, SampleInfo], Mapping[str, float]]


@dataclass(frozen=True)
class Scored:
    """One sample's metrics and its pelvis path ``(T, 2)`` (for the locomotion maps)."""

    metrics: dict[str, float]
    pelvis_xy: np.ndarray | None


def _with_figures(metrics: dict[str, float], figures: Figures | None, j, v, info: SampleInfo) -> dict[str, float]:
    """The paper's metrics, then the whole-motion figures (when asked for) beside them."""
    return metrics if figures is None else {**metrics, **figures(j, v, info)}


def score_locomotion(body, sample: Sample, goal, walkable, config: MetricConfig, figures: Figures | None = None) -> Scored:
    j, v = posed(body, sample.params)
    return Scored(_with_figures(locomotion_metrics(j, v, goal, walkable, config), figures, j, v, sample.info), j[:, 0, :2])


@dataclass(frozen=True)
class InsideBounds:
    """An object SDF queried only inside the object's bounding box (``+inf`` elsewhere):
    the same penetration, since a point outside the box cannot be inside the object, at a
    fraction of the cost for a body that is mostly away from it."""

    sdf: ObjectSDF

    def __call__(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64).reshape(-1, 3)
        lo, hi = self.sdf.bounds
        near = np.all((p >= lo) & (p <= hi), axis=1)
        out = np.full(len(p), np.inf)
        if near.any():
            out[near] = self.sdf(p[near])
        return out


def score_interaction(body, sample: Sample, sdf, goal, config: MetricConfig, surface: np.ndarray | None = None,
                      figures: Figures | None = None) -> Scored:
    j, v = posed(body, sample.params)
    return Scored(_with_figures(interaction_metrics(j, v, sdf, goal, config, surface), figures, j, v, sample.info),
                  j[:, 0, :2])


def score_prediction(body, sample: Sample, gt: tuple[np.ndarray, np.ndarray]) -> Scored:
    j, v = posed(body, sample.params[: len(gt[0])])
    return Scored(prediction_metrics(j, gt[0], v, gt[1]), j[:, 0, :2])

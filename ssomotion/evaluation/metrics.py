"""Benchmark metrics, with the formulas of the DIMOS / SSOMotion evaluation scripts.

Every function is pure and works on numpy arrays in the Z-up world, metres, at ``fps``
frames per second (30 for SSOMotion; the DIMOS scripts ran at 40). Axes are named once:
``T`` frames, ``J`` joints (55 SMPL-X joints, or the first 22 body joints), ``V`` body
vertices, ``N`` points.

Per-sample metrics (one synthesised motion of one episode):

* locomotion: :func:`contact_score`, :func:`goal_reach` (``min_dist``, ``last_dist``,
  ``success``), :func:`locomotion_penetration` (``pene``, ``pene_all``, ``pene_foot``),
  :func:`completion_time` — bundled by :func:`locomotion_metrics`;
* interaction (sit / lie): :func:`interaction_penetration` (``pene_mean``, ``pene_max``),
  :func:`pelvis_goal_distance`, :func:`distance_to_polygon` (``surface_dist``: is the pelvis
  over the seat / bed at the end), plus contact and time — :func:`interaction_metrics`;
* prediction: :func:`mpjpe`, :func:`mpvpe`, :func:`final_pelvis_distance` —
  :func:`prediction_metrics`.

Aggregation over samples (:func:`aggregate`): ``"mean"`` averages every sample (DIMOS);
``"best"`` keeps one sample per episode, chosen by the task's official selection rule
(:data:`LOCOMOTION_SELECTION`, :data:`INTERACTION_SELECTION`), and averages those (the
SSOMotion scripts, 10 samples per episode). Every metric of the kept sample is reported —
the selection is per sample, not per metric.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from ssomotion.body.skeleton import FOOT_JOINTS, NUM_BODY_JOINTS, PELVIS
from ssomotion.data import checks
from ssomotion.data.checks import CONTACT_HEIGHT, CONTACT_SPEED
from ssomotion.errors import ValueRangeError
from ssomotion.model.config import FPS

#: The two ankles (SMPL-X joints 7, 8), for ``pene_foot``'s companion in the official script.
ANKLE_JOINTS: tuple[int, ...] = FOOT_JOINTS[:2]
AGGREGATIONS: tuple[str, ...] = ("mean", "best")


@dataclass(frozen=True)
class MetricConfig:
    """Thresholds of the benchmark metrics (official values as defaults).

    Attributes:
        fps: frame rate of the evaluated motion, frames per second.
        contact_speed: foot speed below which the contact score is not penalised, m/s.
        contact_height: lowest-foot height below which it is not penalised, metres.
        success_dist: a locomotion episode succeeds when ``min_dist`` is below this, metres.
        floor: floor height, metres (the official scenes have the floor at z = 0).
        group_size: samples per episode for the ``best`` aggregation (official: 10).
    """

    fps: float = float(FPS)
    contact_speed: float = CONTACT_SPEED
    contact_height: float = CONTACT_HEIGHT
    success_dist: float = 0.2
    floor: float = 0.0
    group_size: int = 10


DEFAULT_METRICS = MetricConfig()


class WalkablePredicate(Protocol):
    """``is_walkable(xy (N, 2) float64) -> (N,) bool``: whether each floor point is walkable."""

    def __call__(self, xy: np.ndarray) -> np.ndarray: ...


class SignedDistance(Protocol):
    """``sdf(points (N, 3) float64) -> (N,) float64`` metres, negative inside the object."""

    def __call__(self, points: np.ndarray) -> np.ndarray: ...


# --------------------------------------------------------------------------- checks
def _frames(x: np.ndarray, name: str, min_frames: int = 1, width: int | None = None) -> np.ndarray:
    """``x`` as ``(T, K, 3) float64``; raises on a wrong shape or non-finite values."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 3 or a.shape[-1] != 3 or a.shape[0] < min_frames or (width is not None and a.shape[1] < width):
        need = f"(T >= {min_frames}, {'K' if width is None else f'>= {width}'}, 3)"
        raise ValueRangeError(f"{name} must be {need}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueRangeError(f"{name} contains NaN or infinite values")
    return a


def as_walkable(walkable: Any) -> WalkablePredicate:
    """A :class:`WalkablePredicate` from a callable or an object with ``is_walkable(xy)``
    (e.g. :class:`ssomotion.synthesis.navigation.WalkableMap`)."""
    fn = getattr(walkable, "is_walkable", walkable)
    if not callable(fn):
        raise ValueRangeError(f"walkable map must be callable or have is_walkable(xy), got {type(walkable).__name__}")
    return fn


# --------------------------------------------------------------------------- locomotion
def contact_score(joints: np.ndarray, fps: float = DEFAULT_METRICS.fps, floor: float = 0.0,
                  speed: float = CONTACT_SPEED, height: float = CONTACT_HEIGHT) -> float:
    """DIMOS foot-contact score of one motion ``joints (T >= 3, J >= 12, 3)`` (metres), in
    (0, 1]: :func:`ssomotion.data.checks.contact_score` (the one definition) after the
    evaluation's input checks."""
    return float(checks.contact_score(_frames(joints, "joints", 3, 12), fps, floor, speed, height))


def goal_distances_xy(joints: np.ndarray, goal: Sequence[float]) -> np.ndarray:
    """``(T,)`` per-frame horizontal distance (metres) of the joint nearest to ``goal``.

    joints: ``(T, J, 3)`` (the official script uses all 55 SMPL-X joints); goal: ``(2,)`` or
    ``(3,)`` (only x, y are used).
    """
    j = _frames(joints, "joints")
    g = np.asarray(goal, dtype=np.float64).reshape(-1)[:2]
    return np.linalg.norm(j[..., :2] - g, axis=-1).min(axis=-1)


def goal_reach(joints: np.ndarray, goal: Sequence[float], success_dist: float = DEFAULT_METRICS.success_dist) -> dict[str, float]:
    """Distances to the locomotion goal: ``min_dist`` (minimum over frames of
    :func:`goal_distances_xy`), ``last_dist`` (its last frame), ``success`` (1.0 when
    ``min_dist < success_dist`` else 0.0). joints ``(T, J, 3)``, goal ``(2,)``/``(3,)``, metres."""
    d = goal_distances_xy(joints, goal)
    m = float(d.min())
    return {"min_dist": m, "last_dist": float(d[-1]), "success": float(m < success_dist)}


def walkable_fraction(points: np.ndarray, is_walkable: WalkablePredicate) -> np.ndarray:
    """``(T,)`` fraction of the points of each frame whose floor projection is walkable.

    points: ``(T, K, 3)`` vertices or joints; is_walkable: see :class:`WalkablePredicate`.
    """
    return walkable_mask(points, is_walkable).mean(axis=-1)


def walkable_mask(points: np.ndarray, is_walkable: WalkablePredicate) -> np.ndarray:
    """``(T, K) bool``: whether each point's floor projection ``(x, y)`` is walkable."""
    p = _frames(points, "points")
    fn = as_walkable(is_walkable)
    inside = np.asarray(fn(p[..., :2].reshape(-1, 2)), dtype=bool)
    if inside.shape != (p.shape[0] * p.shape[1],):
        raise ValueRangeError(f"is_walkable returned shape {inside.shape} for {p.shape[0] * p.shape[1]} points")
    return inside.reshape(p.shape[:2])


def locomotion_penetration(vertices: np.ndarray, is_walkable: WalkablePredicate, joints: np.ndarray | None = None) -> dict[str, float]:
    """Locomotion "penetration" scores (higher is better), on the TIGHT walkable map.

    Returns ``pene``: mean over frames of the fraction of body vertices whose floor projection
    is walkable (the paper's "loco. pene", official ``pene_vertices_mean``); ``pene_all``: the
    fraction of frames with every vertex walkable (official ``pene_vertices``); with
    ``joints`` also ``pene_foot``: the fraction of frames with all four foot joints walkable.

    vertices: ``(T, V, 3)``; joints: ``(T, J >= 12, 3)`` or None.
    """
    mask = walkable_mask(vertices, is_walkable)  # (T, V)
    out = {"pene": float(mask.mean(axis=-1).mean()), "pene_all": float(mask.all(axis=-1).mean())}
    if joints is not None:
        feet = _frames(joints, "joints", 1, 12)[:, list(FOOT_JOINTS)]
        out["pene_foot"] = float(walkable_mask(feet, is_walkable).all(axis=-1).mean())
    return out


def completion_time(num_frames: int, fps: float = DEFAULT_METRICS.fps) -> float:
    """Seconds the motion takes: ``num_frames / fps`` (the rollout stops when the task is done,
    so the official scripts time the whole synthesised sequence)."""
    if num_frames < 0 or fps <= 0:
        raise ValueRangeError(f"completion time needs num_frames >= 0 and fps > 0, got {num_frames}, {fps}")
    return float(num_frames) / float(fps)


def locomotion_metrics(joints: np.ndarray, vertices: np.ndarray, goal: Sequence[float], is_walkable: WalkablePredicate,
                       config: MetricConfig = DEFAULT_METRICS) -> dict[str, float]:
    """Every locomotion metric of one motion.

    Args:
        joints: ``(T, J >= 12, 3)`` joints (all 55 SMPL-X joints, as the official script).
        vertices: ``(T, V, 3)`` body vertices.
        goal: ``(2,)`` or ``(3,)`` the final goal, metres.
        is_walkable: the tight walkable map (agent radius about 0.05 m).

    Returns ``min_dist``, ``last_dist``, ``success``, ``contact``, ``pene``, ``pene_all``,
    ``pene_foot``, ``time`` (seconds), ``num_frames``.
    """
    j = _frames(joints, "joints", 3, 12)
    out = goal_reach(j, goal, config.success_dist)
    out["contact"] = contact_score(j, config.fps, config.floor, config.contact_speed, config.contact_height)
    out.update(locomotion_penetration(vertices, is_walkable, j))
    out["time"] = completion_time(len(j), config.fps)
    out["num_frames"] = float(len(j))
    return out


# --------------------------------------------------------------------------- interaction
def penetration_per_frame(vertices: np.ndarray, sdf: SignedDistance) -> np.ndarray:
    """``(T,)`` sum over body vertices of ``|SDF|`` where ``SDF < 0`` (inside the object), metres.

    vertices: ``(T, V, 3)``; sdf: the object's own signed distance (see
    :class:`ssomotion.evaluation.object_sdf.ObjectSDF`).
    """
    v = _frames(vertices, "vertices")
    d = np.asarray(sdf(v.reshape(-1, 3)), dtype=np.float64)
    if d.shape != (v.shape[0] * v.shape[1],):
        raise ValueRangeError(f"sdf returned shape {d.shape} for {v.shape[0] * v.shape[1]} points")
    return np.where(d < 0.0, -d, 0.0).reshape(v.shape[:2]).sum(axis=-1)


def interaction_penetration(vertices: np.ndarray, sdf: SignedDistance) -> dict[str, float]:
    """``pene_mean`` / ``pene_max``: mean / max over frames of :func:`penetration_per_frame`."""
    p = penetration_per_frame(vertices, sdf)
    return {"pene_mean": float(p.mean()), "pene_max": float(p.max())}


def pelvis_goal_distance(joints: np.ndarray, goal: Sequence[float]) -> float:
    """Minimum over frames of the 3-D pelvis (joint 0) distance to ``goal (3,)``, metres."""
    j = _frames(joints, "joints")
    return float(np.linalg.norm(j[:, PELVIS] - np.asarray(goal, dtype=np.float64).reshape(3), axis=-1).min())


def distance_to_polygon(point: Sequence[float], polygon: np.ndarray) -> float:
    """Horizontal distance (metres) from ``point (2,)`` to the simple polygon ``(K >= 3, 2)``:
    0 inside or on it, else the distance to its nearest edge."""
    from ssomotion.synthesis.surfaces import inside_polygon

    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if len(poly) < 3:
        raise ValueRangeError(f"a polygon needs >= 3 corners, got {len(poly)}")
    p = np.asarray(point, dtype=np.float64).reshape(-1)[:2]
    if inside_polygon(p, poly):
        return 0.0
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    u = np.clip(((p - a) * ab).sum(1) / np.maximum((ab**2).sum(1), 1e-18), 0.0, 1.0)
    return float(np.linalg.norm(a + u[:, None] * ab - p, axis=1).min())


def interaction_metrics(joints: np.ndarray, vertices: np.ndarray, sdf: SignedDistance, goal: Sequence[float] | None = None,
                        config: MetricConfig = DEFAULT_METRICS, surface: np.ndarray | None = None) -> dict[str, float]:
    """Every sit / lie metric of one motion.

    Args:
        joints: ``(T >= 3, J >= 12, 3)``; vertices: ``(T, V, 3)``.
        sdf: the interaction object's own signed distance.
        goal: ``(3,)`` the interaction goal (target pelvis), or None.
        surface: ``(K, 2)`` the seat / lying surface's polygon, or None.

    Returns ``time`` (seconds), ``pene_mean``, ``pene_max``, ``contact``, ``num_frames``;
    with a goal, ``goal_dist`` and ``last_xy_dist`` (the last frame's pelvis to the goal in
    the horizontal plane); with a surface, ``surface_dist`` (the last frame's pelvis to the
    surface polygon in the horizontal plane, 0 over it: is the body on the seat at the end).
    """
    j = _frames(joints, "joints", 3, 12)
    out = {"time": completion_time(len(j), config.fps)}
    out.update(interaction_penetration(vertices, sdf))
    out["contact"] = contact_score(j, config.fps, config.floor, config.contact_speed, config.contact_height)
    if goal is not None:
        out["goal_dist"] = pelvis_goal_distance(j, goal)
        out["last_xy_dist"] = float(np.linalg.norm(j[-1, PELVIS, :2] - np.asarray(goal, dtype=np.float64).reshape(3)[:2]))
    if surface is not None:
        out["surface_dist"] = distance_to_polygon(j[-1, PELVIS, :2], surface)
    out["num_frames"] = float(len(j))
    return out


# --------------------------------------------------------------------------- prediction
def _pair(pred: np.ndarray, gt: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    p, g = _frames(pred, f"predicted {name}"), _frames(gt, f"ground-truth {name}")
    if p.shape != g.shape:
        raise ValueRangeError(f"predicted and ground-truth {name} differ in shape: {p.shape} vs {g.shape}")
    return p, g


def mpjpe(pred_joints: np.ndarray, gt_joints: np.ndarray, num_joints: int = NUM_BODY_JOINTS) -> float:
    """Mean per-joint position error over frames and the first ``num_joints`` (22) joints, metres.

    pred_joints, gt_joints: ``(T, J >= num_joints, 3)``.
    """
    p, g = _pair(pred_joints, gt_joints, "joints")
    if p.shape[1] < num_joints:
        raise ValueRangeError(f"MPJPE needs {num_joints} joints, got {p.shape[1]}")
    return float(np.linalg.norm(p[:, :num_joints] - g[:, :num_joints], axis=-1).mean())


def mpvpe(pred_vertices: np.ndarray, gt_vertices: np.ndarray) -> float:
    """Mean per-vertex position error over frames and vertices, metres. ``(T, V, 3)`` each."""
    p, g = _pair(pred_vertices, gt_vertices, "vertices")
    return float(np.linalg.norm(p - g, axis=-1).mean())


def final_pelvis_distance(pred_joints: np.ndarray, gt_joints: np.ndarray) -> float:
    """3-D distance between the predicted and the ground-truth pelvis on the last frame (the
    goal), metres. ``(T, J, 3)`` each."""
    p, g = _pair(pred_joints, gt_joints, "joints")
    return float(np.linalg.norm(p[-1, PELVIS] - g[-1, PELVIS]))


def prediction_metrics(pred_joints: np.ndarray, gt_joints: np.ndarray,
                       pred_vertices: np.ndarray | None = None, gt_vertices: np.ndarray | None = None) -> dict[str, float]:
    """Prediction metrics of one window of future frames (official: 30).

    Returns ``mpjpe``, ``goal_dist`` (:func:`final_pelvis_distance`) and, with vertices,
    ``mpvpe``; plus the official "static" references of a body that stays in the first
    ground-truth pose: ``static_mpjpe``, ``static_goal_dist`` (and ``static_mpvpe``).

    pred_joints, gt_joints: ``(T, J >= 22, 3)``; vertices ``(T, V, 3)`` or None.
    """
    _, g = _pair(pred_joints, gt_joints, "joints")
    still = np.broadcast_to(g[:1], g.shape)
    out = {
        "mpjpe": mpjpe(pred_joints, gt_joints),
        "goal_dist": final_pelvis_distance(pred_joints, gt_joints),
        "static_mpjpe": mpjpe(still, g),
        "static_goal_dist": final_pelvis_distance(still, g),
    }
    if (pred_vertices is None) != (gt_vertices is None):
        raise ValueRangeError("MPVPE needs both predicted and ground-truth vertices")
    if pred_vertices is not None:
        out["mpvpe"] = mpvpe(pred_vertices, gt_vertices)
        gv = _frames(gt_vertices, "ground-truth vertices")
        out["static_mpvpe"] = mpvpe(np.broadcast_to(gv[:1], gv.shape), gv)
    return out


# --------------------------------------------------------------------------- aggregation
@dataclass(frozen=True)
class Selection:
    """How ``best`` aggregation picks one sample per episode.

    Attributes:
        score: sample metrics -> a number.
        maximize: keep the sample with the highest score (else the lowest).
        description: the rule in words (written into reports).
    """

    score: Callable[[Mapping[str, float]], float]
    maximize: bool
    description: str


#: The official locomotion rule: the sample with the largest ``contact + pene``.
LOCOMOTION_SELECTION = Selection(lambda m: m["contact"] + m["pene"], True, "max contact + pene (official locomotion script)")
#: The official sit / lie rule. The script writes ``argmin(list(pene_mean) * 5 + list(pene_max))``
#: on Python lists: that repeats and concatenates the lists, and since ``pene_max >= pene_mean``
#: for every sample the index found is always ``argmin(pene_mean)``, the rule applied here.
INTERACTION_SELECTION = Selection(lambda m: m["pene_mean"], False, "min pene_mean (official interaction script, effective rule)")
#: Selection rule per task (prediction has none: the official script averages every sample).
SELECTIONS: Mapping[str, Selection] = {"locomotion": LOCOMOTION_SELECTION, "sit": INTERACTION_SELECTION, "lie": INTERACTION_SELECTION}


def select_best(samples: Sequence[Mapping[str, float]], episode_ids: Sequence[str], selection: Selection) -> list[int]:
    """Index of the selected sample of each episode, in order of first appearance.

    samples: per-sample metric dicts; episode_ids: the episode of each sample (same length).
    Ties go to the earliest sample (as ``np.argmax`` / ``np.argmin``).
    """
    if len(samples) != len(episode_ids):
        raise ValueRangeError(f"{len(samples)} samples but {len(episode_ids)} episode ids")
    groups: dict[str, list[int]] = {}
    for i, e in enumerate(episode_ids):
        groups.setdefault(str(e), []).append(i)
    chosen = []
    for idx in groups.values():
        s = np.array([selection.score(samples[i]) for i in idx], dtype=np.float64)
        chosen.append(idx[int(np.argmax(s) if selection.maximize else np.argmin(s))])
    return chosen


def aggregate(samples: Sequence[Mapping[str, float]], episode_ids: Sequence[str] | None = None, mode: str = "mean",
              selection: Selection | None = None) -> dict[str, Any]:
    """Aggregate per-sample metrics into one table row.

    Args:
        samples: per-sample metric dicts (the same keys in each).
        episode_ids: the episode of each sample (needed for ``best``).
        mode: ``"mean"`` (every sample, DIMOS) or ``"best"`` (one per episode by ``selection``,
            then the mean; SSOMotion).
        selection: the rule for ``best`` (see :data:`SELECTIONS`).

    Returns ``{"metrics": {name: mean}, "aggregation": mode, "num_samples", "num_episodes",
    "selected": [indices] (best only), "selection": description (best only)}``.
    """
    if mode not in AGGREGATIONS:
        raise ValueRangeError(f"aggregation must be one of {AGGREGATIONS}, got {mode!r}")
    if not samples:
        raise ValueRangeError("aggregate: no samples")
    ids = [str(i) for i in (episode_ids if episode_ids is not None else range(len(samples)))]
    if len(ids) != len(samples):
        raise ValueRangeError(f"{len(samples)} samples but {len(ids)} episode ids")
    out: dict[str, Any] = {"aggregation": mode, "num_samples": len(samples), "num_episodes": len(set(ids))}
    if mode == "best":
        if episode_ids is None or selection is None:
            raise ValueRangeError("'best' aggregation needs episode ids and a selection rule")
        keep = select_best(samples, ids, selection)
        out["selected"] = keep
        out["selection"] = selection.description
    else:
        keep = list(range(len(samples)))
    keys = list(samples[0])
    missing = [k for k in keys if any(k not in samples[i] for i in keep)]
    if missing:
        raise ValueRangeError(f"aggregate: metric(s) {missing} missing from some samples")
    out["metrics"] = {k: float(np.mean([samples[i][k] for i in keep])) for k in keys}
    return out

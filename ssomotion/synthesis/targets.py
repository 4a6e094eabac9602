"""Target poses for sit and lie, and the standing approach pose in front of them.

The paper took its sit / lie target poses from COINS; here they are placed by rule on the
object's surface (:mod:`ssomotion.synthesis.surfaces`) and refined like COINS' POSA-style
step (a few Adam steps on translation, yaw and small pose offsets):

* **sit**: the body's sitting pose (:func:`ssomotion.body.poses.body_pose`), facing the
  seat's ``front``, pelvis ``sit_back`` in front of the seat's back edge and as high above
  the seat as the body's thighs / buttocks reach below the pelvis;
* **lie**: the lying pose on the back, head toward the surface's ``head`` with the crown
  ``lie_head_margin`` from the head edge, back on the surface;
* **refinement**: penetration ``mean ReLU(-sdf)`` over the body vertices, contact
  ``|softmin z - surface|`` of the vertices near the pelvis, for sitting also feet on the
  floor, plus L2 priors on the changes;
* **approach**: a standing spot ``approach`` (0.35-0.4 m; official 0.8-1.0, see
  :class:`~ssomotion.synthesis.config.TargetConfig`) in front of the seated pelvis on
  walkable floor, farther out up to ``approach_max`` where that does not fit, facing the
  seat's front (back to the seat); beside the bed for lying. :attr:`TargetPose.leave_xy`
  is where standing up ends (0.6-0.8 m, official).

Body parameters follow :mod:`ssomotion.body.model`: 69 numbers, SMPL-X parameters directly
in the Z-up world; the pelvis is ``J0 + transl`` whatever the orientation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
import torch
from torch import Tensor

from ssomotion.body import skeleton as sk
from ssomotion.body.poses import body_pose
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y, axis_angle_to_matrix, matrix_to_axis_angle, rotation_about_z
from ssomotion.conventions import BODY_POSE, BODY_POSE_DIM, ORIENT, TRANSL
from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.synthesis.config import DEFAULT_TARGET, Range, TargetConfig, pick
from ssomotion.synthesis.instructions import ObjectRef
from ssomotion.body.heading import direction_of, heading_of, heading_of_orient
from ssomotion.synthesis.navigation import Navigator
from ssomotion.synthesis.objects import ObjectCatalog
from ssomotion.synthesis.surfaces import Surface, choose_surface, polygon_frame

SDFQuery = Callable[[Tensor], Tensor]
"""A differentiable signed distance: world points ``(..., 3)`` -> ``(...)`` metres, negative inside."""


@dataclass(frozen=True, eq=False)
class TargetPose:
    """A sit / lie target pose and the standing pose that leads to it.

    Attributes:
        params: ``(69,) float32`` body parameters in the Z-up world.
        kind: ``sit`` or ``lie``.
        object_instance: the object's instance id.
        approach_xy: ``(2,)`` walkable standing spot the walk ends at before sitting /
            lying, metres.
        approach_heading_deg: heading there (0 = +y, counter-clockwise): back to the seat.
        leave_xy: ``(2,)`` walkable spot standing up ends at, metres.
        pelvis: ``(3,)`` world pelvis of ``params``, metres.
        heading_deg: heading of the body: the facing direction when sitting, the head
            direction when lying.
        surface: the surface used (see :mod:`ssomotion.synthesis.surfaces`).
        diagnostics: ``penetration_before`` / ``penetration_after`` (sum of |sdf| over
            vertices inside, metres, the DIMOS interaction measure), ``contact_before`` /
            ``contact_after`` (metres), ``surface_z`` (contact height used).
    """

    params: np.ndarray
    kind: str
    object_instance: int
    approach_xy: np.ndarray
    approach_heading_deg: float
    leave_xy: np.ndarray
    pelvis: np.ndarray
    heading_deg: float
    surface: Surface
    diagnostics: Mapping[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- body helpers
def world_orient(heading_deg: float, lying: bool = False) -> np.ndarray:
    """``(3,)`` global orient of an upright body facing ``heading_deg`` or, with ``lying``,
    of a body on its back whose head points along ``heading_deg``."""
    base = torch.eye(3, dtype=torch.float64) if lying else Y_UP_TO_Z_UP_FACING_Y.to(torch.float64)
    r = rotation_about_z(math.radians(heading_deg), dtype=torch.float64) @ base
    return matrix_to_axis_angle(r).numpy()


def _posed(body_model, params: np.ndarray):
    with torch.no_grad():
        out = body_model(torch.as_tensor(np.asarray(params, np.float32))[None])
    return out.vertices[0].numpy().astype(np.float64), out.joints[0].numpy().astype(np.float64)


def pose_at(body_model, pose: str, heading_deg: float, pelvis: Sequence[float]) -> np.ndarray:
    """``(69,) float32`` named body pose (``sit`` / ``lie`` / ``stand``) with the pelvis at
    ``pelvis`` (world ``(3,)``)."""
    orient = world_orient(heading_deg, lying=pose == "lie")
    j0 = body_model.rest_pelvis().detach().cpu().numpy().astype(np.float64)
    transl = np.asarray(pelvis, float) - j0
    return np.concatenate([orient, body_pose(pose), transl]).astype(np.float32)


def standing_params(body_model, xy: Sequence[float], heading_deg: float, floor_z: float) -> np.ndarray:
    """``(69,) float32`` standing pose above ``xy`` facing ``heading_deg``, soles on ``floor_z``
    (the one standing start: the CLI's, the evaluation's and the viewer's)."""
    return pose_at(body_model, "stand", heading_deg, (xy[0], xy[1], floor_z + _stand_pelvis_height(body_model)))


@functools.lru_cache(maxsize=8)
def _stand_pelvis_height(body_model) -> float:
    """Height (m) of the standing pose's pelvis above its soles (a turn about the vertical
    does not change it, so one posed mesh per body)."""
    v, _ = _posed(body_model, pose_at(body_model, "stand", 0.0, (0.0, 0.0, 0.0)))
    return float(-v[:, 2].min())


def surface_height_at(sdf: SDFQuery, xy: Sequence[float], height: float, reach: float = 0.1) -> float:
    """World z where the SDF surface is above ``xy`` near ``height`` (within ``reach``):
    the highest inside point of the vertical line, or ``height`` when it finds none."""
    z = torch.arange(height + reach, height - reach, -0.0025, dtype=torch.float32)
    pts = torch.stack([torch.full_like(z, float(xy[0])), torch.full_like(z, float(xy[1])), z], -1)
    with torch.no_grad():
        d = sdf(pts).numpy()
    inside = np.flatnonzero(d <= 0)
    return float(z[inside[0]] + d[inside[0]]) if len(inside) else float(height)


def _softmin(x: Tensor, tau: float) -> Tensor:
    """Soft minimum of ``x`` (last dim): the softmax(-x / tau)-weighted mean, which lies
    between the minimum and the mean (no ``-tau log n`` bias like ``-tau logsumexp``)."""
    return (torch.softmax(-x / tau, dim=-1) * x).sum(-1)


# --------------------------------------------------------------------------- placement
def _sit_pelvis_xy(surface: Surface, front: np.ndarray, knee: float, near_xy, config: TargetConfig) -> np.ndarray:
    """Pelvis ``(2,)`` on a seat: ``sit_back`` in front of its back edge, or farther forward
    so that the knees (``knee`` metres in front of the pelvis) clear the front edge, but
    never beyond the seat's middle."""
    poly, centroid, _ = polygon_frame(surface)
    side = np.array([front[1], -front[0]])
    back = float((poly @ front).min())
    edge = float((poly @ front).max())
    along = min(max(back + config.sit_back, edge + config.knee_clearance - knee), (back + edge) / 2)
    lat = poly @ side
    across = float(centroid @ side)
    if near_xy is not None:
        margin = min(0.25, (lat.max() - lat.min()) / 2)
        across = float(np.clip(np.asarray(near_xy, float)[:2] @ side, lat.min() + margin, lat.max() - margin))
    return along * front + across * side


def _lie_pelvis_xy(surface: Surface, head: np.ndarray, crown: float, soles: float, config: TargetConfig) -> np.ndarray:
    poly, centroid, _ = polygon_frame(surface)
    side = np.array([head[1], -head[0]])
    proj = poly @ head
    hi = float(proj.max()) - config.lie_head_margin - crown
    lo = float(proj.min()) + soles
    along = hi if hi >= lo else (hi + lo) / 2
    return along * head + float(centroid @ side) * side


def _initial(body_model, kind: str, surface: Surface, sdf: SDFQuery, near_xy, config: TargetConfig) -> tuple[np.ndarray, float, float]:
    """Initial ``(params (69,), heading_deg, contact height)`` before refinement."""
    if kind == "sit":
        d = np.asarray(surface["front"], float)
        d = d / np.linalg.norm(d)
        heading = math.degrees(heading_of(d))
        v, j = _posed(body_model, pose_at(body_model, "sit", heading, (0.0, 0.0, 0.0)))
        near = np.linalg.norm(v[:, :2], axis=1) < config.contact_radius["sit"]
        below = -float(v[near & (v[:, 2] < 0), 2].min())
        knee = float(np.mean(j[[4, 5], :2] @ d))
        xy = _sit_pelvis_xy(surface, d, knee, near_xy, config)
    else:
        d = np.asarray(surface["head"], float)
        d = d / np.linalg.norm(d)
        heading = math.degrees(heading_of(d))
        v, j = _posed(body_model, pose_at(body_model, "lie", heading, (0.0, 0.0, 0.0)))
        below = -float(v[:, 2].min())
        along = v[:, :2] @ d
        xy = _lie_pelvis_xy(surface, d, float(along.max()), float(-along.min()), config)
    top = surface_height_at(sdf, xy, float(surface["height"]))
    return pose_at(body_model, "sit" if kind == "sit" else "lie", heading, (xy[0], xy[1], top + below)), heading, top


def refine(body_model, params: np.ndarray, kind: str, sdf: SDFQuery, surface_z: float, floor_z: float,
           config: TargetConfig = DEFAULT_TARGET) -> tuple[np.ndarray, dict[str, float]]:
    """Adam steps on translation and yaw (rigid, ``steps``), then also small pose offsets
    (``pose_steps``, through the body model) of one pose ``(69,)``.

    Loss: ``w_penetration * mean ReLU(-sdf(v))`` over the vertices, ``w_contact *
    |softmin z - surface_z|`` of the vertices within ``contact_radius`` of the pelvis
    (horizontally, below it), for ``sit`` ``w_floor * |softmin z - floor_z|`` of the foot
    vertices, and L2 priors on the pose offsets, the shift and the yaw change. The rigid
    stage (on about ``rigid_vertices`` vertices) turns the posed vertices about the
    vertical through the pelvis, which is what turning the global orient does. Returns the
    refined ``(69,) float32`` (the start when refining made the loss worse) and before /
    after measures on all vertices.
    """
    dtype = body_model.dtype
    p0 = torch.as_tensor(np.asarray(params, np.float32), dtype=dtype)
    r0 = axis_angle_to_matrix(p0[ORIENT])
    with torch.no_grad():
        out0 = body_model(p0[None])
    v0, j0 = out0.vertices[0], out0.joints[0]
    pelvis0 = j0[sk.PELVIS]
    rel = v0 - pelvis0
    contact_ids = torch.nonzero((rel[:, :2].norm(dim=1) < config.contact_radius[kind]) & (rel[:, 2] < 0)).squeeze(1)
    foot_ids = torch.nonzero(torch.cdist(v0, j0[list(sk.FOOT_JOINTS)]).min(1).values < 0.12).squeeze(1)

    shift = torch.zeros(3, dtype=dtype, requires_grad=True)
    yaw = torch.zeros((), dtype=dtype, requires_grad=True)
    dpose = torch.zeros(BODY_POSE_DIM, dtype=dtype, requires_grad=True)
    stride = max(1, len(v0) // config.rigid_vertices)
    sub = torch.unique(torch.cat([torch.arange(0, len(v0), stride), contact_ids, foot_ids]))
    sub_contact = torch.searchsorted(sub, contact_ids)
    sub_foot = torch.searchsorted(sub, foot_ids)

    def params_now() -> Tensor:
        orient = matrix_to_axis_angle(rotation_about_z(yaw, dtype=dtype) @ r0)
        return torch.cat([orient, p0[BODY_POSE] + dpose, p0[TRANSL] + shift])

    def rigid_vertices() -> Tensor:
        return rel[sub] @ rotation_about_z(yaw, dtype=dtype).T + pelvis0 + shift

    def posed_vertices() -> Tensor:
        return body_model(params_now()[None]).vertices[0]

    def loss_terms(v: Tensor, contact: Tensor, feet: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        pene = torch.relu(-sdf(v))
        touch = (_softmin(v[contact, 2], config.softmin) - surface_z).abs()
        floor = (_softmin(v[feet, 2], config.softmin) - floor_z).abs() if kind == "sit" else torch.zeros((), dtype=dtype)
        loss = (config.w_penetration * pene.mean() + config.w_contact * touch + config.w_floor * floor
                + config.w_pose * dpose.square().sum() + config.w_shift * shift.square().sum() + config.w_yaw * yaw.square())
        return loss, pene, touch

    def measure() -> tuple[float, float, float]:
        with torch.no_grad():
            loss, pene, touch = loss_terms(posed_vertices(), contact_ids, foot_ids)
        return loss.item(), pene.sum().item(), touch.item()

    def run(opt: torch.optim.Optimizer, steps: int, rigid: bool) -> None:
        for _ in range(steps):
            opt.zero_grad()
            v, c, f = (rigid_vertices(), sub_contact, sub_foot) if rigid else (posed_vertices(), contact_ids, foot_ids)
            loss_terms(v, c, f)[0].backward()
            opt.step()

    loss0, pene0, touch0 = measure()
    run(torch.optim.Adam([shift, yaw], lr=config.lr), config.steps, rigid=True)
    run(torch.optim.Adam([shift, yaw, dpose], lr=config.lr), config.pose_steps, rigid=False)
    loss1, pene1, touch1 = measure()
    diag = {"penetration_before": pene0, "contact_before": touch0, "penetration_after": pene1, "contact_after": touch1}
    if loss1 > loss0:  # never return something worse than the start
        diag.update(penetration_after=pene0, contact_after=touch0)
        return np.asarray(params, np.float32).copy(), diag
    return params_now().detach().numpy().astype(np.float32), diag


# --------------------------------------------------------------------------- approach
def _spot(navigator: Navigator, origin: np.ndarray, direction: np.ndarray, distances: Sequence[float],
          turns: Sequence[float] = (0, 15, -15, 30, -30, 45, -45, 60, -60),
          target_box: np.ndarray | None = None, near_first: bool = False,
          from_xy: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """First walkable ``origin + d * rotate(direction, turn)`` (loose map first, then
    tighter) from which the straight way to ``origin`` is clear, and its direction from
    ``origin``; None when there is none (the body has nowhere to stand there: a spot farther
    off would be reached through what blocks these). ``near_first``: the least turn, then
    the first of ``distances``, that fits on any map (tried loose to tight) wins over a
    roomier spot farther off (a sit's approach: one stands close to a seat, straight in
    front of it where that fits); otherwise the loosest map that has a spot wins. With
    ``from_xy``, a spot must also be reachable from there (:meth:`Navigator.can_reach`).

    Clear: every point of the segment is walkable on that map or inside ``target_box``
    (``(2, 2)`` xy box of the object sat / lain on, grown by the map's agent radius and a
    cell); None: not checked. A spot behind a cabinet that closes the seat in is not one."""
    def fits(radius: str, turn: float, dist: float) -> tuple[np.ndarray, np.ndarray] | None:
        walk = navigator.map(radius)
        a = math.radians(turn)
        d = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ direction
        xy = origin + dist * d
        if not walk.is_walkable(xy):
            return None
        if target_box is not None:
            grow = walk.radius + walk.cell
            pts = walk.segment_points(xy, origin)
            inside = np.all((pts >= target_box[0] - grow) & (pts <= target_box[1] + grow), axis=1)
            if not np.all(inside | walk.is_walkable(pts)):
                return None
        if from_xy is not None and not navigator.can_reach(from_xy, xy):
            return None
        return xy, d

    radii = tuple(navigator.config.radii)
    order = ((r, t, d) for t in turns for d in distances for r in radii) if near_first else \
        ((r, t, d) for r in radii for t in turns for d in distances)
    return next((found for found in (fits(*o) for o in order) if found is not None), None)


class NoApproachError(SSOMotionError):
    """No standing spot fits where a target pose is approached from (see :func:`approach_spots`)."""


def _distances(r: Range, rng: np.random.Generator | None, beyond: float | None = None) -> list[float]:
    """A draw from ``r``, the rest of ``r`` and then, up to ``beyond`` (m), farther out:
    the spot is as near as fits straight ahead before it turns."""
    first = pick(r, rng)
    out = [first] + [float(x) for x in np.linspace(r[0], r[1], 5) if abs(x - first) > 1e-9]
    if beyond is not None and beyond > r[1]:
        out += [float(x) for x in np.arange(r[1] + 0.05, beyond + 1e-9, 0.05)]
    return out


def approach_spots(navigator: Navigator, kind: str, pelvis: np.ndarray, heading_deg: float, surface: Surface,
                   near_xy, config: TargetConfig, rng: np.random.Generator | None,
                   target_box: np.ndarray | None = None) -> tuple[np.ndarray, float, np.ndarray]:
    """``(approach_xy, approach_heading_deg, leave_xy)`` of a target pose (see the module);
    ``target_box`` ``(2, 2)``: the object's xy box, through which alone the way from the
    approach spot to the pelvis may leave the walkable floor.

    Raises :class:`NoApproachError` when no spot fits."""
    p = np.asarray(pelvis, float)[:2]
    if kind == "sit":
        front = direction_of(math.radians(heading_deg))
        found = _spot(navigator, p, front, _distances(config.approach, rng, config.approach_max), target_box=target_box,
                      near_first=True, from_xy=near_xy)
        if found is None:
            raise NoApproachError(f"no standing spot {config.approach[0]:g}-{config.approach_max:g} m in front of the seat "
                                  "(within 60 degrees of its front) has room for a body and a clear way to it")
        approach, d = found
        leave = _spot(navigator, p, front, _distances(config.leave, rng), target_box=target_box)
        return approach, math.degrees(heading_of(d)), approach if leave is None else leave[0]
    head = direction_of(math.radians(heading_deg))
    poly, _, _ = polygon_frame(surface)
    options = []
    for side in (np.array([head[1], -head[0]]), np.array([-head[1], head[0]])):
        edge = float(((poly - p) @ side).max())
        found = _spot(navigator, p, side, [edge + x for x in _distances(config.lie_approach, rng)], turns=(0, 15, -15, 30, -30),
                      target_box=target_box)
        if found is None:
            continue
        xy, d = found
        off = float(np.linalg.norm(xy - (p + (edge + config.lie_approach[0]) * side)))
        near = 0.0 if near_xy is None else float(np.linalg.norm(xy - np.asarray(near_xy, float)[:2]))
        options.append((round(off, 1), near, xy, d))
    if not options:
        raise NoApproachError(f"no standing spot {config.lie_approach[0]:g}-{config.lie_approach[1]:g} m beside the bed "
                              "on either side has room for a body and a clear way to it")
    _, _, xy, d = min(options, key=lambda o: (o[0], o[1]))
    return xy, math.degrees(heading_of(d)), xy


# --------------------------------------------------------------------------- entry point
def resolve_object(scene: Scene | None, occ: SceneOccupancy, obj: SceneObject | ObjectRef | int,
                   catalog: ObjectCatalog | None = None) -> SceneObject:
    """The :class:`SceneObject` meant by ``obj`` (an object, a reference or an instance id)."""
    if isinstance(obj, SceneObject):
        return obj
    catalog = catalog if catalog is not None else ObjectCatalog.build(scene, occ)
    return catalog.get(obj.instance if isinstance(obj, ObjectRef) else int(obj))


def target_pose(scene: Scene | None, occ: SceneOccupancy, obj: SceneObject | ObjectRef | int, action: str, body_model,
                *, navigator: Navigator | None = None, sdf: SDFQuery | None = None, near_xy: Sequence[float] | None = None,
                part_xy: Sequence[float] | None = None, catalog: ObjectCatalog | None = None, config: TargetConfig = DEFAULT_TARGET,
                rng: np.random.Generator | None = None) -> TargetPose:
    """The ``sit`` / ``lie`` target pose on ``obj`` and its approach.

    Args:
        scene: the scene (objects and annotated surfaces), or None for an SSO alone.
        occ: its occupancy (walkable floor, SDF, surfaces of unannotated objects).
        obj: the object, an :class:`ObjectRef` or an instance id.
        action: ``sit`` or ``lie``.
        body_model: a :class:`~ssomotion.body.BodyModel`.
        navigator: walkable maps of ``occ`` (built when not given).
        sdf: differentiable scene SDF (default: :class:`ssomotion.model.sdf.SceneSDF` of ``occ``).
        near_xy: where the body comes from: picks among several seats (a sofa's cushions),
            the place along a long seat and the side of a bed.
        part_xy: which part of the object is meant (:attr:`ObjectRef.part`): when given,
            it picks the seat / place instead of ``near_xy`` (which still picks the side
            the body approaches from).
        rng: draws the approach distances (default: the middle of their ranges).

    Raises:
        SSOMotionError: the action is not sit / lie, or the object has nothing to sit / lie on.
        NoApproachError: no standing spot beside it fits a body (a seat boxed in by walls).
    """
    if action not in ("sit", "lie"):
        raise SSOMotionError(f"target poses exist for sit and lie, not {action!r}")
    o = resolve_object(scene, occ, obj, catalog)
    navigator = navigator if navigator is not None else Navigator(occ)
    if sdf is None:
        from ssomotion.model.sdf import SceneSDF

        sdf = SceneSDF.from_occupancy(occ).query
    place_xy = near_xy if part_xy is None else part_xy
    surface = choose_surface(o, action, occ, navigator.floor_z, place_xy, config.bed_edge_depth, config.surfaces)
    params, heading, top = _initial(body_model, action, surface, sdf, place_xy, config)
    params, diag = refine(body_model, params, action, sdf, top, navigator.floor_z, config)
    _, joints = _posed(body_model, params)
    pelvis = joints[sk.PELVIS]
    heading = _body_heading(params, action)
    try:
        approach, approach_heading, leave = approach_spots(navigator, action, pelvis, heading, surface, near_xy, config, rng,
                                                           np.asarray(o.bbox, float)[:, :2])
    except NoApproachError as e:
        raise NoApproachError(f"cannot {action} on {o.category} #{o.instance}: {e} (walls or furniture box it in)") from None
    diag["surface_z"] = top
    return TargetPose(params, action, o.instance, approach, approach_heading, leave, pelvis, heading, surface, diag)


def _body_heading(params: np.ndarray, kind: str) -> float:
    """Heading (degrees) of a posed body: its facing (sit) or head direction (lie), from the orient."""
    return math.degrees(heading_of_orient(params[ORIENT], 2 if kind == "sit" else 1))

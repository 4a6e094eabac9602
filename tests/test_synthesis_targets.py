"""Sit / lie target poses, their refinement and the standing approach pose."""

from __future__ import annotations

import math

from functools import lru_cache

import numpy as np
import pytest
import torch

from ssomotion.body import default_body_model
from ssomotion.errors import SSOMotionError
from ssomotion.model.sdf import SceneSDF
from ssomotion.occupancy import BodyFrame, voxelize
from ssomotion.scene.rooms import demo_room
from ssomotion.synthesis.config import DEFAULT_TARGET
from ssomotion.body.heading import direction_of
from ssomotion.synthesis.navigation import Navigator
from ssomotion.synthesis.objects import ObjectCatalog
from ssomotion.synthesis.surfaces import inside_polygon, polygon_frame, rectangle, surface_from_occupancy
from ssomotion.synthesis.targets import pose_at, refine, standing_params, target_pose, world_orient

SOFA, ARMCHAIR, BED, CHAIR = 1, 4, 6, 9



@lru_cache(maxsize=1)
def demo():
    scene = demo_room()
    occ = voxelize(scene)
    return scene, occ, Navigator(occ), SceneSDF.from_occupancy(occ), default_body_model()


@lru_cache(maxsize=None)
def target(instance: int, action: str):
    scene, occ, nav, sdf, body = demo()
    return target_pose(scene, occ, instance, action, body, navigator=nav, sdf=sdf.query)


def posed(params):
    body = demo()[4]
    with torch.no_grad():
        out = body(torch.as_tensor(params)[None])
    return out.vertices[0].numpy(), out.joints[0].numpy()


def angle_between(a_deg: float, b_deg: float) -> float:
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0)


# --------------------------------------------------------------------------- conventions
@pytest.mark.parametrize("heading", [-135.0, -30.0, 0.0, 60.0, 180.0])
@pytest.mark.slow
def test_world_orient_faces_the_heading(heading):
    body = demo()[4]
    _, joints = posed(pose_at(body, "stand", heading, (1.0, 2.0, 0.9)))
    frame = BodyFrame.from_joints(joints)
    assert angle_between(frame.heading_deg, heading) < 1.0
    np.testing.assert_allclose(joints[0], (1.0, 2.0, 0.9), atol=1e-5)


def test_lying_orient_points_the_head():
    body = demo()[4]
    _, joints = posed(pose_at(body, "lie", 90.0, (0.0, 0.0, 0.5)))
    head = joints[15] - joints[0]
    assert head[0] < -0.4 and abs(head[1]) < 0.05 and abs(head[2]) < 0.1  # toward -x, flat
    assert world_orient(90.0, lying=True) == pytest.approx([0.0, 0.0, np.pi / 2], abs=1e-6)


def test_standing_params_on_the_floor():
    body = demo()[4]
    v, j = posed(standing_params(body, (0.5, -0.5), 30.0, floor_z=0.1))
    assert v[:, 2].min() == pytest.approx(0.1, abs=1e-4)
    np.testing.assert_allclose(j[0, :2], (0.5, -0.5), atol=1e-5)


# --------------------------------------------------------------------------- sitting
@pytest.mark.parametrize("instance", [SOFA, ARMCHAIR, CHAIR])
def test_sitting_pose_on_the_seat(instance):
    scene, occ, nav, sdf, _ = demo()
    tp = target(instance, "sit")
    seat = tp.surface
    assert tp.kind == "sit" and tp.object_instance == instance and tp.params.shape == (69,)
    v, j = posed(tp.params)
    np.testing.assert_allclose(tp.pelvis, j[0], atol=1e-5)
    # pelvis above the seat polygon, about a buttock's depth above the seat height
    assert inside_polygon(j[0, :2], np.asarray(seat["polygon"]))
    assert 0.05 <= j[0, 2] - seat["height"] <= 0.2
    # the contact height is the SDF's seat top (up to a voxel above the mesh's seat)
    assert 0.0 <= tp.diagnostics["surface_z"] - seat["height"] <= demo()[1].voxel_size + 1e-6
    assert 0.08 <= j[0, 2] - tp.diagnostics["surface_z"] <= 0.17
    # facing the seat's front
    assert angle_between(tp.heading_deg, np.degrees(np.arctan2(-seat["front"][0], seat["front"][1]))) < 5.0
    assert angle_between(BodyFrame.from_joints(j).heading_deg, tp.heading_deg) < 5.0
    # feet near the floor, hips not below the seat
    feet = v[np.linalg.norm(v[:, None] - j[[7, 8, 10, 11]][None], axis=-1).min(1) < 0.12]
    assert -0.03 <= feet[:, 2].min() - nav.floor_z <= 0.06
    # penetration low and lowered by the refinement
    d = tp.diagnostics
    assert d["penetration_after"] < d["penetration_before"]
    assert d["penetration_after"] < 2.0
    assert sdf.query_np(v).min() > -0.04
    assert d["contact_after"] < 0.01


@pytest.mark.parametrize("instance", [SOFA, ARMCHAIR, CHAIR])
def test_approach_is_walkable_and_in_front(instance):
    _, _, nav, _, _ = demo()
    tp = target(instance, "sit")
    front = direction_of(math.radians(tp.heading_deg))
    offset = tp.approach_xy - tp.pelvis[:2]
    assert DEFAULT_TARGET.approach[0] - 0.05 <= np.linalg.norm(offset) <= DEFAULT_TARGET.approach[1] + 0.05
    assert offset @ front > 0.4 * np.linalg.norm(offset)  # within 60 degrees of the front
    assert nav.is_walkable(tp.approach_xy, "loose") or nav.is_walkable(tp.approach_xy, "tight")
    assert angle_between(tp.approach_heading_deg, np.degrees(np.arctan2(-offset[0], offset[1]))) < 1.0  # back to the seat
    leave = tp.leave_xy - tp.pelvis[:2]
    assert DEFAULT_TARGET.leave[0] - 0.05 <= np.linalg.norm(leave) <= DEFAULT_TARGET.leave[1] + 0.05
    assert nav.is_walkable(tp.leave_xy, "tight")


def test_sofa_approach_goes_straight_out_where_it_is_free():
    # the armchairs have free floor straight in front of them in the demo room
    tp = target(ARMCHAIR, "sit")
    assert angle_between(tp.approach_heading_deg, tp.heading_deg) <= 30.0


@pytest.mark.parametrize("dz", [-0.05, 0.06])
def test_refinement_repairs_a_displaced_pose(dz):
    scene, occ, nav, sdf, body = demo()
    tp = target(ARMCHAIR, "sit")
    moved = tp.params.copy()
    moved[68] += dz  # sunk into the seat / floating above it
    fixed, diag = refine(body, moved, "sit", sdf.query, tp.diagnostics["surface_z"], nav.floor_z)
    if dz < 0:
        assert diag["penetration_after"] < 0.5 * diag["penetration_before"]
    else:
        assert diag["contact_after"] < 0.5 * diag["contact_before"]
    assert abs(fixed[68] - tp.params[68]) < abs(dz)


# --------------------------------------------------------------------------- lying
def test_lying_pose_along_the_bed():
    scene, occ, nav, sdf, _ = demo()
    tp = target(BED, "lie")
    bed = tp.surface
    head_dir = np.asarray(bed["head"], float)
    v, j = posed(tp.params)
    axis = j[15, :2] - j[0, :2]
    assert np.degrees(np.arccos(axis @ head_dir / np.linalg.norm(axis))) < 10.0  # head toward the headboard
    poly = np.asarray(bed["polygon"])
    assert inside_polygon(j[0, :2], poly) and inside_polygon(j[15, :2], poly)
    inside = np.mean([inside_polygon(p, poly) for p in v[::20, :2]])
    assert inside > 0.9
    assert 0.05 <= j[0, 2] - bed["height"] <= 0.25
    assert np.ptp(j[:22, 2]) < 0.35  # flat
    d = tp.diagnostics
    assert d["penetration_after"] < d["penetration_before"]
    # approach beside the bed, walkable, back to the bed
    side = tp.approach_xy - tp.pelvis[:2]
    assert abs(side @ head_dir) < 0.5 * np.linalg.norm(side)
    assert nav.is_walkable(tp.approach_xy, "tight")


@pytest.mark.slow
def test_lying_on_the_sofa_and_sitting_on_the_bed_edge():
    lie = target(SOFA, "lie")
    assert angle_between(lie.heading_deg, 90.0) < 10.0  # the sofa's head arm is at -x
    sit = target(BED, "sit")
    assert sit.surface["source"] == "lie-edge"
    assert angle_between(sit.heading_deg, 90.0) < 5.0  # out of the bed's free (west) side
    assert sit.pelvis[0] > 1.2  # on the bed


def test_nothing_to_lie_on_is_an_error():
    scene, occ, nav, sdf, body = demo()
    with pytest.raises(SSOMotionError, match="armchair #4 has no surface large enough to lie on"):
        target_pose(scene, occ, ARMCHAIR, "lie", body, navigator=nav, sdf=sdf.query)
    with pytest.raises(SSOMotionError, match="sit and lie, not 'walk'"):
        target_pose(scene, occ, ARMCHAIR, "walk", body, navigator=nav, sdf=sdf.query)


# --------------------------------------------------------------------------- surfaces from the SSO
def test_surfaces_found_in_the_sso():
    scene, occ, nav, _, _ = demo()
    catalog = ObjectCatalog.build(None, occ)
    sofa = catalog.find("sofa")
    seat = surface_from_occupancy(occ, sofa, "seat", nav.floor_z)
    truth = scene.object(SOFA).surfaces[0]
    assert abs(seat["height"] - truth["height"]) <= occ.voxel_size
    np.testing.assert_allclose(seat["front"], truth["front"], atol=1e-6)
    bed = surface_from_occupancy(occ, catalog.find("bed"), "lie", nav.floor_z)
    truth = scene.object(BED).surfaces[0]
    np.testing.assert_allclose(bed["head"], truth["head"], atol=1e-6)
    _, _, area = polygon_frame(bed)
    assert area == pytest.approx(polygon_frame(truth)[2], rel=0.15)
    chairs = catalog.candidates("chair")
    for c in chairs:
        s = surface_from_occupancy(occ, c, "seat", nav.floor_z)
        truth = min((o for o in scene.objects if o.label == c.label), key=lambda o: np.abs(o.bbox - c.bbox).max())
        np.testing.assert_allclose(s["front"], truth.surfaces[0]["front"], atol=1e-6)


@pytest.mark.slow
def test_target_pose_from_the_sso_alone():
    _, occ, nav, sdf, body = demo()
    catalog = ObjectCatalog.build(None, occ)
    sofa = catalog.find("couch")
    tp = target_pose(None, occ, sofa, "sit", body, navigator=nav, sdf=sdf.query, catalog=catalog)
    assert tp.surface["source"] == "occupancy"
    assert angle_between(tp.heading_deg, 180.0) < 5.0  # the demo sofa faces -y
    assert tp.diagnostics["penetration_after"] < 3.0
    bed = target_pose(None, occ, catalog.find("bed"), "sit", body, navigator=nav, sdf=sdf.query, catalog=catalog)
    assert bed.surface["source"] == "lie-edge"


def test_rectangle_is_minimum_area_and_grid_aligned():
    pts = np.array([[x, y] for x in np.arange(0, 1.0, 0.04) for y in np.arange(0, 0.4, 0.04)])
    corners, centre, axes, half = rectangle(pts, pad=0.02)
    np.testing.assert_allclose(np.abs(axes), np.eye(2), atol=1e-9)
    np.testing.assert_allclose(half, (0.5, 0.2), atol=1e-9)
    rot = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    _, _, axes_r, half_r = rectangle(pts @ rot.T)
    assert abs(abs(axes_r[0] @ rot[:, 0]) - 1) < 1e-3
    np.testing.assert_allclose(half_r, (0.48, 0.18), atol=0.01)


@pytest.mark.slow
def test_an_object_part_picks_the_seat():
    """``part_xy`` (an :class:`ObjectRef`'s ``part``) puts the pelvis on the sofa seat it
    names, whichever side the body comes from; without it the seat nearest the body wins."""
    from ssomotion.evaluation.metrics import distance_to_polygon

    scene, occ, nav, sdf, body = demo()
    seats = [np.asarray(s["polygon"], float) for s in scene.objects[SOFA - 1].surfaces if s["kind"] == "seat"]
    assert scene.objects[SOFA - 1].instance == SOFA and len(seats) == 3
    far_end = seats[0].mean(0) + 3.0 * (seats[0].mean(0) - seats[2].mean(0))  # beyond seat 0, away from seat 2
    for k, seat in enumerate(seats):
        tp = target_pose(scene, occ, SOFA, "sit", body, navigator=nav, sdf=sdf.query, near_xy=far_end, part_xy=seat.mean(0))
        assert distance_to_polygon(tp.pelvis[:2], seat) == 0.0, k
        assert np.linalg.norm(tp.pelvis[:2] - seat.mean(0)) < 0.2  # centred across the seat, set back toward the back-rest
    nearest = target_pose(scene, occ, SOFA, "sit", body, navigator=nav, sdf=sdf.query, near_xy=far_end)
    assert distance_to_polygon(nearest.pelvis[:2], seats[0]) == 0.0


def test_approach_distances_try_the_range_then_farther_out():
    """A sit's standing spot is searched from the drawn distance through its range (0.35-0.4
    m: where the seated feet will be), then outward in 5 cm steps up to ``approach_max``."""
    from ssomotion.synthesis.targets import _distances

    d = _distances(DEFAULT_TARGET.approach, None, DEFAULT_TARGET.approach_max)
    lo, hi = DEFAULT_TARGET.approach
    assert d[0] == pytest.approx((lo + hi) / 2) and all(lo <= x <= hi for x in d[:5])
    assert d[5:] == pytest.approx(np.arange(hi + 0.05, DEFAULT_TARGET.approach_max + 1e-9, 0.05).tolist())
    assert _distances(DEFAULT_TARGET.leave, None) == _distances(DEFAULT_TARGET.leave, None, None)  # no farther spots

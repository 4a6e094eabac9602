"""The motion video in a walled room: the body is visible in every sampled frame (real
pyvista rendering, off-screen): the follow camera never stands behind a wall and the walls
on its side are cut away. The same check fails for the old fixed camera offset."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from qt_helpers import require_display

require_display()


def _body_share(view, t: int) -> float:
    """Share of the body's projected box whose pixels the body changes (frame vs the same
    view without the body)."""
    img = view.frame(t).astype(np.int16)
    view.body_actor.SetVisibility(False)
    view.plotter.render()
    bg = view.plotter.screenshot(return_img=True).astype(np.int16)
    view.body_actor.SetVisibility(True)
    xy = view.project(view.verts[t][::25])
    h, w = img.shape[:2]
    x0, y0 = np.clip(np.floor(xy.min(0)).astype(int), 0, [w - 1, h - 1])
    x1, y1 = np.clip(np.ceil(xy.max(0)).astype(int), 0, [w - 1, h - 1])
    if x1 <= x0 or y1 <= y0:
        return 0.0  # off the picture
    changed = np.abs(img - bg).max(-1)[y0 : y1 + 1, x0 : x1 + 1] > 30
    return float(changed.mean())


@pytest.fixture(scope="module")
def walled():
    """The demo room (four walls) and standing bodies 0.7 m inside each wall."""
    from ssomotion.body.model import default_body_model
    from ssomotion.occupancy.voxelizer import voxelize
    from ssomotion.scene.rooms import demo_room
    from ssomotion.synthesis.navigation import Navigator
    from ssomotion.synthesis.targets import standing_params

    scene = demo_room()
    occ = voxelize(scene)
    body = default_body_model()
    nav = Navigator(occ)
    walk = nav.map("loose")
    lo, hi = occ.min_bound[:2] + 0.7, occ.max_bound[:2] - 0.7
    mid = (lo + hi) / 2
    spots = [(mid[0], lo[1], 0.0), (hi[0], mid[1], 90.0), (mid[0], hi[1], 180.0), (lo[0], mid[1], -90.0)]
    params = []
    for x, y, h in spots:
        xy, _ = walk.nearest((x, y))
        params.append(standing_params(body, xy, h, nav.floor_z))
    with torch.no_grad():
        out = body(torch.as_tensor(np.stack(params)))
    return SimpleNamespace(scene=scene, occ=occ), out.vertices.numpy(), np.asarray(out.faces)


def test_the_body_is_visible_in_every_frame_of_a_walled_room(walled):
    from ssomotion.synthesis.video import MotionView

    ctx, verts, faces = walled
    view = MotionView(ctx, verts, faces, size=(320, 240))
    try:
        shares = [_body_share(view, t) for t in range(len(verts))]
    finally:
        view.close()
    assert min(shares) > 0.15, shares


def test_the_check_sees_a_body_hidden_behind_a_wall(walled, monkeypatch):
    """The old video camera (a fixed offset from the pelvis, no cut-away) stands outside the
    room for a body near a wall: the check finds that frame."""
    from ssomotion.render.camera import FollowCamera
    from ssomotion.synthesis.video import MotionView

    ctx, verts, faces = walled

    def fixed(self, occ, lo, hi, view_angle, aspect):
        focal = (np.asarray(lo) + np.asarray(hi)) / 2
        return focal + np.array([1.2, -1.8, 2.4]), focal

    monkeypatch.setattr(FollowCamera, "place", fixed)
    view = MotionView(ctx, verts, faces, size=(320, 240), walls="solid")
    try:
        shares = [_body_share(view, t) for t in range(len(verts))]
    finally:
        view.close()
    assert min(shares) < 0.05, shares

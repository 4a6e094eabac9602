"""The follow camera (the viewer's key F, and the videos'): keeps the body in view, never from inside a wall.

The camera looks at the centre of the body's bounding box from a kept direction (the view
direction when follow was switched on, or after the user turned the view), at the distance
at which the box's bounding sphere fits the view with :attr:`FollowCamera.margin`. The ray
from the body to that position is marched through the scene's SSO voxels
(:func:`clear_distance`); when a wall or furniture is in the way, the camera tries steeper
elevations, then other azimuths, and otherwise stands just in front of the first occupied
voxel of the clearest direction. Units: metres, world Z up; directions are unit ``(3,)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ssomotion.occupancy.sso import SceneOccupancy

#: Elevation of the default follow direction, and the range a kept direction is clamped to, degrees.
DEFAULT_ELEVATION = 35.0
ELEVATION_RANGE = (10.0, 85.0)


def direction_of(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit ``(3,)`` from the target toward the camera: azimuth counter-clockwise from +x,
    elevation above the horizon."""
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])


def angles_of(direction) -> tuple[float, float]:
    """``(azimuth_deg, elevation_deg)`` of a direction (inverse of :func:`direction_of`)."""
    d = np.asarray(direction, np.float64)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    return math.degrees(math.atan2(d[1], d[0])), math.degrees(math.asin(float(np.clip(d[2], -1.0, 1.0))))


def clear_distance(occ: SceneOccupancy, origin, direction, max_dist: float, skip: float = 0.0,
                   clearance: float | None = None) -> float:
    """How far (metres, at most ``max_dist``) a camera may stand from ``origin (3,)`` along the
    unit ``direction (3,)`` before the first occupied voxel, keeping ``clearance`` (default:
    two voxels) in front of it. Voxels closer than ``skip`` are ignored (the furniture the
    body sits or lies on)."""
    voxel = float(occ.voxel_size)
    clearance = 2.0 * voxel if clearance is None else float(clearance)
    step = voxel / 2.0
    t = np.arange(step, max_dist + clearance + step, step)
    pts = np.asarray(origin, np.float64)[None] + t[:, None] * np.asarray(direction, np.float64)[None]
    hit = (occ.lookup(occ.voxel_of(pts)) >= 0) & (t >= skip)
    if not hit.any():
        return float(max_dist)
    return float(max(0.0, min(max_dist, t[int(np.argmax(hit))] - clearance)))


@dataclass
class FollowCamera:
    """Camera placement that follows a body (see the module docstring).

    Attributes:
        direction: unit ``(3,)`` from the body toward the camera.
        margin: the body's bounding sphere fills ``1 / margin`` of the narrower field of view.
        min_distance: never closer than this when the way is clear, metres.
    """

    direction: np.ndarray = field(default_factory=lambda: direction_of(-60.0, DEFAULT_ELEVATION))
    margin: float = 1.3
    min_distance: float = 1.5

    def keep_direction(self, direction) -> None:
        """Follow from ``direction`` from now on (elevation clamped to :data:`ELEVATION_RANGE`)."""
        az, el = angles_of(direction)
        if not ELEVATION_RANGE[0] <= el <= ELEVATION_RANGE[1]:
            el = DEFAULT_ELEVATION
        self.direction = direction_of(az, el)

    def needed_distance(self, radius: float, view_angle_deg: float, aspect: float) -> float:
        """Distance at which a sphere of ``radius`` fits the view: ``view_angle_deg`` is the
        vertical field of view, ``aspect`` width / height."""
        half_v = math.radians(view_angle_deg) / 2.0
        half = min(half_v, math.atan(math.tan(half_v) * max(aspect, 1e-3)))
        return max(self.min_distance, self.margin * radius / math.sin(half))

    def candidates(self) -> list[np.ndarray]:
        """Directions to try, in order: the kept one, steeper ones, then other azimuths."""
        az, el = angles_of(self.direction)
        out = [self.direction]
        out += [direction_of(az, e) for e in np.arange(el + 10.0, ELEVATION_RANGE[1] + 1e-6, 10.0)]
        for da in (30, -30, 60, -60, 90, -90, 135, -135, 180):
            out += [direction_of(az + da, el), direction_of(az + da, 60.0)]
        return out

    def place(self, occ: SceneOccupancy | None, box_lo, box_hi, view_angle_deg: float,
              aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """``(position, focal_point)``, each ``(3,)``: the camera for a body whose bounding
        box is ``[box_lo, box_hi]`` (world, metres) in scene ``occ`` (None: no obstacles)."""
        lo, hi = np.asarray(box_lo, np.float64), np.asarray(box_hi, np.float64)
        focal = (lo + hi) / 2.0
        radius = float(np.linalg.norm(hi - lo)) / 2.0
        need = self.needed_distance(radius, view_angle_deg, aspect)
        if occ is None or len(occ) == 0:
            return focal + self.direction * need, focal
        best, best_d = self.direction, -1.0
        for d in self.candidates():
            clear = clear_distance(occ, focal, d, need, skip=min(0.5, radius))
            if clear >= need - 1e-9:
                return focal + d * need, focal
            if clear > best_d:
                best, best_d = d, clear
        return focal + best * best_d, focal


def apply_camera(plotter, position, focal) -> None:
    """Point ``plotter``'s camera (Z up) and refit its clipping range."""
    cam = plotter.camera
    cam.focal_point = tuple(float(v) for v in focal)
    cam.position = tuple(float(v) for v in position)
    cam.up = (0.0, 0.0, 1.0)
    plotter.renderer.ResetCameraClippingRange()

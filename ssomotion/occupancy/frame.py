"""The body frame and the body-centred sensor lattice in world coordinates.

Body frame: origin at the pelvis; x = right hip - left hip (SMPL-X joints 2 and 1)
projected to the horizontal; z = world up; y = z x x (forward). Because z is always world
up, the frame is a pelvis position plus a *heading*: the yaw of the forward (+y) axis,
0 = facing world +y, counter-clockwise positive about +z (90 degrees faces world -x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig

LEFT_HIP, RIGHT_HIP = 1, 2


@dataclass(frozen=True)
class BodyFrame:
    """A pelvis position and heading.

    Attributes:
        pelvis: ``(3,) float64`` world position, metres.
        heading: yaw of the body's forward axis, radians (see module docstring).
    """

    pelvis: np.ndarray
    heading: float

    def __post_init__(self) -> None:
        p = np.asarray(self.pelvis, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all() or not math.isfinite(self.heading):
            raise ValueRangeError(f"body frame: pelvis must be 3 finite numbers and heading finite, got {self.pelvis!r}, {self.heading!r}")
        object.__setattr__(self, "pelvis", p)
        object.__setattr__(self, "heading", float(self.heading))

    @classmethod
    def from_heading_deg(cls, pelvis, heading_deg: float) -> "BodyFrame":
        return cls(np.asarray(pelvis, float), math.radians(heading_deg))

    @classmethod
    def from_joints(cls, joints: np.ndarray) -> "BodyFrame":
        """Frame of a posed body from its joints ``(J >= 3, 3)`` in world coordinates."""
        joints = np.asarray(joints, dtype=np.float64)
        x = joints[RIGHT_HIP] - joints[LEFT_HIP]
        if math.hypot(x[0], x[1]) < 1e-9:
            raise ValueRangeError("body frame: the hip axis is vertical; the heading is undefined")
        return cls(joints[0], math.atan2(x[1], x[0]))

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.heading)

    @property
    def rotation(self) -> np.ndarray:
        """``(3, 3)`` body-to-world rotation; columns are the body x, y, z axes in world."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Body-frame points ``(..., 3)`` to world ``(..., 3)``."""
        local = np.asarray(local, np.float64)
        return local @ self.rotation.T + self.pelvis

    def to_local(self, world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` to the body frame ``(..., 3)``."""
        return (np.asarray(world, np.float64) - self.pelvis) @ self.rotation


def sensor_world_xy(frame: BodyFrame, i: np.ndarray, j: np.ndarray, grid: SensorGridConfig = DEFAULT_GRID) -> tuple[np.ndarray, np.ndarray]:
    """World x, y of sensors with lattice indices ``i`` (body x) and ``j`` (body y).

    Elementwise on broadcastable integer arrays; the one definition both tri-plane
    implementations use, so their sensor positions agree bit for bit.
    """
    cx, cy, _ = grid.center
    lx = (np.asarray(i) - cx) * grid.spacing
    ly = (np.asarray(j) - cy) * grid.spacing
    c, s = math.cos(frame.heading), math.sin(frame.heading)
    return frame.pelvis[0] + (lx * c - ly * s), frame.pelvis[1] + (lx * s + ly * c)


def sensor_world_z(frame: BodyFrame, k: np.ndarray, grid: SensorGridConfig = DEFAULT_GRID) -> np.ndarray:
    """World z of sensors with lattice index ``k`` (body z = world up)."""
    return frame.pelvis[2] + (np.asarray(k) - grid.center[2]) * grid.spacing


def sensor_points(frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID, stride: int = 1) -> np.ndarray:
    """World positions of the sensors, ``(X', Y', Z', 3) float64`` (every ``stride``-th)."""
    nx, ny, nz = grid.shape
    i, j, k = np.arange(0, nx, stride), np.arange(0, ny, stride), np.arange(0, nz, stride)
    wx, wy = sensor_world_xy(frame, i[:, None], j[None, :], grid)
    wz = sensor_world_z(frame, k, grid)
    shape = (len(i), len(j), len(k))
    return np.stack([np.broadcast_to(wx[..., None], shape), np.broadcast_to(wy[..., None], shape),
                     np.broadcast_to(wz[None, None, :], shape)], -1)

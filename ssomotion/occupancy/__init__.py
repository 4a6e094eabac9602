"""Scene semantic occupancy (SSO), the body frame, the sensor grid and tri-plane maps."""

from ssomotion.occupancy.config import DEFAULT_GRID, DEFAULT_VOXEL, SensorGridConfig, VoxelConfig
from ssomotion.occupancy.frame import BodyFrame, sensor_points
from ssomotion.occupancy.official import read_compact_occ, write_compact_occ
from ssomotion.occupancy.sso import SceneOccupancy, load_occupancy
from ssomotion.occupancy.triplane import (
    MODEL_PLANES,
    PLANES,
    PlaneMap,
    TriPlaneMaps,
    compute_triplanes,
    triplane_dense,
    triplane_fast,
)
from ssomotion.occupancy.voxelize import voxelize

__all__ = [
    "DEFAULT_GRID", "DEFAULT_VOXEL", "SensorGridConfig", "VoxelConfig", "BodyFrame", "sensor_points",
    "read_compact_occ", "write_compact_occ", "SceneOccupancy", "load_occupancy", "MODEL_PLANES", "PLANES",
    "PlaneMap", "TriPlaneMaps", "compute_triplanes", "triplane_dense", "triplane_fast", "voxelize",
]

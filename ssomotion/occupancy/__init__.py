"""Scene semantic occupancy (SSO), the body frame, the sensor grid and tri-plane maps.

Names are imported lazily (PEP 562), so importing a light submodule such as
:mod:`ssomotion.occupancy.config` does not load the compiled tri-plane kernel.
"""

from __future__ import annotations

from ssomotion.lazy import lazy_exports

_EXPORTS = {
    "DEFAULT_GRID": "config", "DEFAULT_VOXEL": "config", "SensorGridConfig": "config", "VoxelConfig": "config",
    "BodyFrame": "frame", "sensor_points": "frame",
    "read_compact_occ": "official", "write_compact_occ": "official",
    "SceneOccupancy": "sso", "load_occupancy": "files",
    "MODEL_PLANES": "triplane", "PLANES": "triplane", "PlaneMap": "triplane", "TriPlaneMaps": "triplane",
    "compute_triplanes": "triplane", "triplane_dense": "triplane", "triplane_fast": "triplane",
    "voxelize": "voxelizer",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

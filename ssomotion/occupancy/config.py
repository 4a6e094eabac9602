"""Configuration of the scene semantic occupancy and the body-centred sensor grid.

Every number here is the paper's / official code's value and lives here only.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VoxelConfig:
    """Scene semantic occupancy (SSO) resolution.

    Attributes:
        voxel: edge of a voxel, metres (paper: 4 cm).
        sample_spacing: largest spacing between surface samples, as a fraction of ``voxel``.
            Below 1, neighbouring samples are less than a voxel apart, so the occupied
            voxels of a connected surface are 26-connected and a closed surface gives a
            closed voxel shell (no 6-connected leak through it).
    """

    voxel: float = 0.04
    sample_spacing: float = 0.9


@dataclass(frozen=True)
class SensorGridConfig:
    """The body-centred sensor grid and its bi-directional tri-plane decomposition.

    Sensors sit on a regular lattice of ``spacing`` around the pelvis: ``shape`` = (X, Y, Z)
    sensors, x and y in [-2, 2] m, z in [-1.6, 1.6] m for the defaults (101 x 101 x 81).

    Attributes:
        shape: sensor counts along the body x (right), y (forward), z (up) axes.
        spacing: sensor spacing, metres (equal to the SSO voxel in the paper).
        down_offset: the top-down map looks down from this many sensors above the pelvis
            slice (official code: ``_decompz(offset=10)``, i.e. 0.4 m above the pelvis).
        empty_depth: depth, in sensor steps, of a ray that hits nothing (51 = 2.04 m).
    """

    shape: tuple[int, int, int] = (101, 101, 81)
    spacing: float = 0.04
    down_offset: int = 10
    empty_depth: int = 51

    def __post_init__(self) -> None:
        longest = max(max(max(c, n - 1 - c) for c, n in zip(self.center, self.shape)), self.down_start)
        if self.empty_depth <= longest or min(self.shape) < 1 or not self.spacing > 0:
            raise ValueError(f"SensorGridConfig: empty_depth must exceed the longest ray ({longest} steps), shape >= 1, spacing > 0")

    @property
    def center(self) -> tuple[int, int, int]:
        """Index of the pelvis sensor along each axis ((50, 50, 40) for the defaults)."""
        return tuple((n - 1) // 2 for n in self.shape)  # type: ignore[return-value]

    @property
    def half_extent(self) -> tuple[float, float, float]:
        """Half size of the grid box in metres ((2.0, 2.0, 1.6) for the defaults)."""
        return tuple(c * self.spacing for c in self.center)  # type: ignore[return-value]

    @property
    def down_start(self) -> int:
        """z index the top-down map starts from (50 for the defaults)."""
        return self.center[2] + self.down_offset

    @property
    def num_sensors(self) -> int:
        x, y, z = self.shape
        return x * y * z


DEFAULT_VOXEL = VoxelConfig()
DEFAULT_GRID = SensorGridConfig()

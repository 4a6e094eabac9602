"""Builders of small scenes and occupancies for the occupancy tests."""

from __future__ import annotations

import numpy as np
import trimesh

from ssomotion.occupancy import SceneOccupancy
from ssomotion.scene import Scene
from ssomotion.semantics.vocab import GLOBAL


def mesh_scene(mesh: trimesh.Trimesh, label: str = "wall", color=(128, 128, 128), name: str = "mesh") -> Scene:
    n = len(mesh.vertices)
    return Scene(name, np.asarray(mesh.vertices, float), np.asarray(mesh.faces), np.tile(np.uint8(color), (n, 1)),
                 labels=np.full(n, GLOBAL.id_of(label), np.int32))


def random_occupancy(rng: np.random.Generator, grid=(60, 50, 40), n: int = 3000, voxel: float = 0.04,
                     min_bound=(-1.0, -0.5, 0.0)) -> SceneOccupancy:
    grid = np.asarray(grid)
    keys = rng.choice(int(np.prod(grid)), size=min(n, int(np.prod(grid))), replace=False)
    idx = np.stack(np.unravel_index(keys, tuple(grid)), 1)
    rgb = rng.integers(0, 256, (len(idx), 3))
    lab = rng.integers(1, len(GLOBAL), len(idx))
    return SceneOccupancy.from_voxels(idx, rgb, lab, voxel, np.asarray(min_bound, float), grid, name="random")


def wall_occupancy(iy: int = 50, grid=(100, 100, 80), label: str = "wall") -> SceneOccupancy:
    """A full wall of voxels at y index ``iy`` (min_bound 0, 4 cm voxels)."""
    gx, _, gz = grid
    i, k = np.meshgrid(np.arange(gx), np.arange(gz), indexing="ij")
    idx = np.stack([i.ravel(), np.full(i.size, iy), k.ravel()], 1)
    rgb = np.tile([200, 10, 10], (len(idx), 1))
    return SceneOccupancy.from_voxels(idx, rgb, np.full(len(idx), GLOBAL.id_of(label)), 0.04, np.zeros(3), np.asarray(grid))

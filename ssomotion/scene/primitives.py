"""Closed primitive meshes (axis-aligned boxes, vertical cylinders) in plain numpy.

They are exactly the meshes ``trimesh.creation.box(bounds=...)`` and
``trimesh.creation.cylinder(radius, height, sections, transform=translation)`` give (same
vertices, same order, same faces; ``tests/test_primitives.py`` compares them), built
without importing trimesh, whose import (networkx, scipy.spatial) costs about 0.7 s of
``ssomotion synthesize``'s start-up in the procedural rooms.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

#: trimesh's ``tol.merge``: vertices are merged on a 1e-8 grid, and revolved triangles with
#: an area below it are dropped.
_MERGE = 1e-8
_DIGITS = 8

#: The unit cube of trimesh's ``creation.box`` (its ``resources/templates/box.json``).
_BOX_VERTICES = np.array(
    [[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1], [1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]], dtype=np.float64)
_BOX_FACES = np.array(
    [[1, 3, 0], [4, 1, 0], [0, 3, 2], [2, 4, 0], [1, 7, 3], [5, 1, 4],
     [5, 7, 1], [3, 7, 2], [6, 4, 2], [2, 7, 6], [6, 5, 4], [7, 5, 6]], dtype=np.int64)


class Mesh(NamedTuple):
    """A triangle mesh: ``vertices (V, 3) float64`` and ``faces (F, 3) int64``."""

    vertices: np.ndarray
    faces: np.ndarray


def box_mesh(bounds: Sequence[Sequence[float]]) -> Mesh:
    """The box between the corners ``bounds = [lo, hi]`` (8 vertices, 12 outward triangles)."""
    bounds = np.array(bounds, dtype=np.float64)
    if bounds.shape != (2, 3):
        raise ValueError("bounds must be (2, 3) float")
    vertices = _BOX_VERTICES.copy()
    vertices *= np.ptp(bounds, axis=0)
    vertices += bounds[0]
    return Mesh(vertices, _BOX_FACES.copy())


def cylinder_mesh(radius: float, height: float, sections: int = 32, center: Sequence[float] = (0.0, 0.0, 0.0)) -> Mesh:
    """A cylinder along +z of ``radius`` and ``height`` centred on ``center``, its side made
    of ``sections`` wedges, capped at both ends (trimesh's revolution of the profile
    ``(0, -h/2) (r, -h/2) (r, h/2) (0, h/2)``, then its duplicate vertices merged)."""
    half = abs(float(height)) / 2.0
    profile = np.array([[0, -half], [radius, -half], [radius, half], [0, half]], dtype=np.float64)
    # revolve: one copy of the profile per angle, the closing copy left out
    theta = np.linspace(0, np.pi * 2.0, sections + 1)
    points = np.column_stack((np.cos(theta), np.sin(theta)))
    per = len(profile)
    vertices = np.column_stack((
        np.tile(points, (1, per)).reshape((-1, 2)) * np.tile(profile[:, 0], len(points)).reshape((-1, 1)),
        np.tile(profile[:, 1], len(points)),
    ))[:-per]
    quad = np.array([0, per, 1, 1, per, per + 1])
    single = np.tile(quad, per - 1).reshape((-1, 3))
    single += np.tile(np.arange(per - 1), (2, 1)).T.reshape((-1, 1))
    tri = vertices[single]
    area = np.sqrt((np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) ** 2).sum(axis=1)) / 2.0
    single = single[area > _MERGE]
    offset = np.tile(np.arange(sections) * per, (len(single), 1)).T.reshape((-1, 1))
    faces = (np.tile(single.ravel(), sections).reshape((-1, 3)) + offset) % len(vertices)
    # the translation (trimesh leaves a transform within 1e-8 of the identity out)
    center = np.asarray(center, dtype=np.float64)
    if np.abs(center).max() >= _MERGE:
        vertices = vertices + center
    # merge coincident vertices (the cap centres), keeping first occurrences in order
    keys = np.round(vertices * 10**_DIGITS).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Mesh(vertices[first[order]], rank[inverse.reshape(-1)][faces])

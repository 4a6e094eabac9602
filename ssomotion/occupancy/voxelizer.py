"""Voxelise a :class:`~ssomotion.scene.Scene` into a :class:`SceneOccupancy`.

The surface is sampled on a barycentric lattice per triangle whose spacing is at most
``sample_spacing * voxel`` (each triangle with ``n`` subdivisions per edge, ``n`` from its
longest edge), so neighbouring samples are closer than a voxel: the voxels of a connected
surface are 26-connected and a closed mesh gives a closed voxel shell. Colour = mean of
the samples' (barycentrically interpolated) vertex colours, label = majority label
(samples take the label of their nearest triangle corner, or the face label), void voxels
are dropped. Bounds follow the official convention
(``min_bound = min(vertices) - voxel / 2``, ``grid_size = ceil(extent / voxel)``).
"""

from __future__ import annotations

from typing import Iterator

import numpy as np
from tqdm.auto import tqdm

from ssomotion.occupancy.config import DEFAULT_VOXEL, VoxelConfig
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene
from ssomotion.semantics.vocab import GLOBAL, to_global

_CHUNK = 200_000  # triangles per batch (bounds memory for huge meshes)


def voxelize(scene: Scene, voxel: float | None = None, config: VoxelConfig = DEFAULT_VOXEL,
             progress: bool = False) -> SceneOccupancy:
    """Voxelise ``scene`` at ``voxel`` metres (default ``config.voxel`` = 0.04).

    Returns the occupancy with global labels; ``progress`` shows a bar for big meshes.
    """
    vs = float(voxel if voxel is not None else config.voxel)
    verts = np.asarray(scene.vertices, np.float64)
    min_bound = verts.min(0) - 0.5 * vs
    max_bound = verts.max(0) + 0.5 * vs
    grid_size = np.ceil((max_bound - min_bound) / vs).astype(np.int64)
    h = config.sample_spacing * vs

    keys_l, rgb_l, lab_l = [], [], []
    face_labels = scene.face_labels
    vert_labels = None if face_labels is not None else np.asarray(scene.labels)
    colors = np.asarray(scene.colors, np.float64)
    faces = np.asarray(scene.faces)
    chunks = range(0, len(faces), _CHUNK)
    samples = []
    if vert_labels is not None:
        # per-vertex labels: every used vertex once, then only the non-corner lattice points
        used = np.zeros(len(verts), bool)
        used[faces.reshape(-1)] = True
        samples.append(iter([(verts[used], colors[used], vert_labels[used])]))
    for start in chunks:
        f = faces[start:start + _CHUNK]
        fl = None if face_labels is None else np.asarray(face_labels)[start:start + _CHUNK]
        samples.append(_samples(verts, f, colors, vert_labels, fl, h))
    for batch in tqdm(samples, desc=f"voxelise {scene.name}", unit="batch", disable=not progress or len(samples) < 3):
        for pts, cols, labs in batch:
            ijk = np.floor((pts - min_bound) / vs).astype(np.int64)
            np.clip(ijk, 0, grid_size - 1, out=ijk)
            keys_l.append((ijk[:, 0] * grid_size[1] + ijk[:, 1]) * grid_size[2] + ijk[:, 2])
            rgb_l.append(cols)
            lab_l.append(labs)
    keys = np.concatenate(keys_l)
    rgb = np.concatenate(rgb_l)
    lab = np.concatenate(lab_l).astype(np.int64)

    uniq, inv = np.unique(keys, return_inverse=True)
    counts = np.bincount(inv, minlength=len(uniq)).astype(np.float64)
    mean = np.stack([np.bincount(inv, weights=rgb[:, c], minlength=len(uniq)) for c in range(3)], 1) / counts[:, None]
    label = _majority(inv, lab, len(uniq), len(scene.vocabulary))
    if scene.vocabulary is not GLOBAL:
        label = to_global(scene.vocabulary)[label]
    keep = label > 0
    uniq, mean, label = uniq[keep], mean[keep], label[keep]
    gy, gz = grid_size[1], grid_size[2]
    index = np.stack([uniq // (gy * gz), (uniq // gz) % gy, uniq % gz], 1)
    return SceneOccupancy.from_voxels(
        index, np.clip(np.floor(mean), 0, 255), label, vs, min_bound, grid_size,
        name=scene.name, what=f"voxelised scene {scene.name!r}",
    )


def _majority(group: np.ndarray, label: np.ndarray, n_groups: int, n_labels: int) -> np.ndarray:
    """Per group the most frequent label (ties: the smaller id, as ``bincount().argmax()``)."""
    pair = group.astype(np.int64) * n_labels + label
    up, cnt = np.unique(pair, return_counts=True)
    g, lab = up // n_labels, up % n_labels
    # sort by group, then count descending, then label ascending; take the first per group
    order = np.lexsort((lab, -cnt, g))
    g_sorted = g[order]
    first = np.ones(len(order), bool)
    first[1:] = g_sorted[1:] != g_sorted[:-1]
    out = np.zeros(n_groups, np.int64)
    out[g_sorted[first]] = lab[order][first]
    return out


def _samples(verts, faces, colors, vert_labels, face_labels, h) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield (points (S, 3), colours (S, 3) float, labels (S,)) on a per-triangle lattice."""
    tri = verts[faces]  # (F, 3, 3)
    edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], 1)
    longest = np.sqrt((edges ** 2).sum(-1)).max(1)
    n_sub = np.maximum(1, np.ceil(longest / h).astype(np.int64))
    for n in np.unique(n_sub):
        sel = np.nonzero(n_sub == n)[0]
        bary = _lattice(int(n), corners=face_labels is not None)  # (P, 3)
        if len(bary) == 0:
            continue
        # cap memory: process in slices of at most ~4M samples
        step = max(1, 4_000_000 // len(bary))
        for s in range(0, len(sel), step):
            idx = sel[s:s + step]
            f = faces[idx]
            pts = _interpolate(bary, verts[f])
            cols = _interpolate(bary, colors[f])
            if face_labels is not None:
                labs = np.repeat(face_labels[idx], len(bary))
            else:
                corner = np.argmax(bary, axis=1)  # nearest corner of each lattice point
                labs = vert_labels[f][:, corner].reshape(-1)
            yield pts, cols, labs


def _interpolate(bary: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric points ``(P, 3)`` of triangles ``(F, 3, D)`` -> ``(F * P, D)``."""
    out = bary[None, :, 0, None] * corners[:, None, 0]
    out += bary[None, :, 1, None] * corners[:, None, 1]
    out += bary[None, :, 2, None] * corners[:, None, 2]
    return out.reshape(-1, corners.shape[-1])


def _lattice(n: int, corners: bool = True) -> np.ndarray:
    """Barycentric coordinates ``(P, 3)`` of the triangle lattice with ``n`` steps per edge
    (without the three corners when ``corners`` is False)."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    m = (i + j) <= n
    if not corners:
        m &= ~(((i == 0) & (j == 0)) | ((i == n) & (j == 0)) | ((i == 0) & (j == n)))
    i, j = i[m], j[m]
    return np.stack([n - i - j, i, j], 1).astype(np.float64) / n

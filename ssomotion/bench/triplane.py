"""Tri-plane speed: fast path vs the dense reference on the demo room, and voxelisation of
a 1M-triangle mesh."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import trimesh
from tqdm.auto import tqdm

from ssomotion.occupancy import BodyFrame, triplane_dense, triplane_fast, voxelize
from ssomotion.scene import Scene


@dataclass(frozen=True)
class TriplaneBenchConfig:
    poses: int = 20
    repeats: int = 5  # fast-path timings per pose (median taken)
    mesh_faces: int = 1_000_000
    seed: int = 0


def bench_poses(scene: Scene, n: int, seed: int) -> list[BodyFrame]:
    """``n`` seeded standing poses inside the room's floor area (pelvis 0.93 m up)."""
    rng = np.random.default_rng(seed)
    lo, hi = scene.bounds
    xy = rng.uniform(lo[:2] + 0.5, hi[:2] - 0.5, (n, 2))
    heads = rng.uniform(-180, 180, n)
    return [BodyFrame.from_heading_deg([x, y, 0.93], h) for (x, y), h in zip(xy, heads)]


def million_triangle_scene(scene: Scene, faces: int) -> Scene:
    """``scene`` with triangles split into four until it has about ``faces`` triangles (the
    last round splits only as many as needed). Each new triangle keeps its parent's label
    (per-face labels); colours are interpolated at the new vertices."""
    v, f = np.asarray(scene.vertices), np.asarray(scene.faces)
    colors, labels = scene.colors.astype(np.float64), scene.face_label_array()
    while len(f) < faces:
        need = (faces - len(f) + 2) // 3  # each split adds 3 faces
        split = np.zeros(len(f), bool)
        split[: min(need, len(f))] = True
        # trimesh keeps the unsplit faces first, then four children per split face in order
        parent = np.concatenate([np.flatnonzero(~split), np.repeat(np.flatnonzero(split), 4)])
        v, f, attrs = trimesh.remesh.subdivide(v, f, face_index=np.flatnonzero(split), vertex_attributes={"c": colors})
        colors, labels = attrs["c"], labels[parent]
    return Scene(f"{scene.name}_{len(f)}tri", v, f, np.clip(colors, 0, 255).astype(np.uint8),
                 face_labels=labels.astype(np.int32))


def run_triplane_bench(cfg: TriplaneBenchConfig = TriplaneBenchConfig(), progress: bool = True) -> dict:
    """Returns ``fast_ms`` (median per frame), ``dense_ms``, ``ratio``, ``identical`` and
    ``voxelize_s`` (1M-triangle mesh)."""
    from ssomotion.scene.rooms import demo_room

    room = demo_room()
    occ = voxelize(room)
    frames = bench_poses(room, cfg.poses, cfg.seed)
    triplane_fast(occ, frames[0])  # load / compile the kernel outside the timings
    fast_t, dense_t, identical = [], [], True
    for fr in tqdm(frames, desc="tri-plane poses", disable=not progress):
        t0 = time.perf_counter()
        ref = triplane_dense(occ, fr)
        dense_t.append(time.perf_counter() - t0)
        runs = []
        for _ in range(cfg.repeats):
            t0 = time.perf_counter()
            out = triplane_fast(occ, fr)
            runs.append(time.perf_counter() - t0)
        fast_t.append(float(np.median(runs)))
        identical &= ref.equals(out)
    from ssomotion.bench.official_style import dense_scene_tensor, triplane_official_style

    scene_t = dense_scene_tensor(occ)
    official_t, agree = [], []
    for fr in frames:
        t0 = time.perf_counter()
        off = triplane_official_style(scene_t, occ, fr)
        official_t.append(time.perf_counter() - t0)
        ours = triplane_fast(occ, fr)
        agree.append(np.mean([(off[p][4].numpy().astype(np.int64) == ours[p].label).mean() for p in off]))
    big = million_triangle_scene(room, cfg.mesh_faces)
    t0 = time.perf_counter()
    voxelize(big)
    vox_s = time.perf_counter() - t0
    fast_ms, dense_ms = 1e3 * float(np.median(fast_t)), 1e3 * float(np.median(dense_t))
    return {
        "scene": room.name,
        "voxels": len(occ),
        "poses": cfg.poses,
        "fast_ms": round(fast_ms, 3),
        "dense_ms": round(dense_ms, 2),
        "ratio": round(dense_ms / fast_ms, 1) if fast_ms > 0 else math.inf,
        "identical": bool(identical),
        "official_style_ms": round(1e3 * float(np.median(official_t)), 2),
        "ratio_official_style": round(1e3 * float(np.median(official_t)) / fast_ms, 1) if fast_ms > 0 else math.inf,
        "official_style_label_agreement": round(float(np.mean(agree)), 5),
        "voxelize_faces": int(len(big.faces)),
        "voxelize_s": round(vox_s, 3),
    }

"""The built-in mannequin: a body model of our own, written in the SMPL-X ``.npz`` format.

SMPL-X files are licensed and cannot be shipped, so ssomotion generates a stand-in that
``smplx.SMPLX`` loads exactly as it loads a real file. It is **not** SMPL-X: it has the
same joint tree and array layout, with a surface and rig built here from solids.

How it is made (:func:`build_mannequin`):

1. A skeleton: the 55 SMPL-X joints of an adult 1.70 m tall (:func:`rest_joints`),
   in SMPL-X's rest frame (y up, facing +z, left = +x, T-pose, palms down). As in SMPL-X
   the template is not centred on its pelvis: the pelvis sits at :data:`PELVIS_REST`.
2. A surface: round cones, ellipsoids and rounded boxes per segment (:func:`body_primitives`),
   smoothly united, sampled at 5 mm and meshed by marching cubes into **one closed manifold
   mesh**, Taubin-smoothed and decimated to about 10 500 vertices. The soles are flat.
3. Skinning weights: every vertex takes the joint of its nearest solid, then the one-hot
   labels are diffused over the surface by a heat solve, ``(M + L_kappa) W = M W0``, whose
   diffusion length is set per joint (7 cm along the spine, 3.5-5 cm at the hips, knees,
   shoulders, 7 mm at the finger joints), and only between parts that meet at a joint.
   Rows are non-negative and sum to 1; the blend runs across each joint, so a 90-degree
   knee or hip bend neither tears nor collapses the surface (volume within a few percent).
4. ``J_regressor``: each joint is a non-negative combination (summing to 1) of the vertices
   around it, solved so that ``J_regressor @ v_template`` hits the skeleton.
5. Vertex ids that smplx hard-codes (nose, eyes, ears, toes, heels, fingertips; up to 9929)
   are moved to the matching places of this mesh, and the 51 face landmarks lie on the face,
   so smplx's 127 output joints mean what they mean for SMPL-X.
6. ``shapedirs`` has 20 columns, laid out as in the SMPL-X 1.0 files: 10 shape directions
   (0 stature, 1 girth, 2 leg length, 3 shoulder width, 4 belly, 5 arm length, 6 head size,
   7 hip width, 8 torso length, 9 neck length) and 10 expression directions (zeros: the
   mannequin has no face rig). smplx therefore uses 10 betas and 10 expression coefficients.
   ``posedirs`` (V, 3, 486) is all zeros: no pose-corrective blend shapes.

The result is cached (:func:`mannequin_path`) under ``$SSOMOTION_CACHE/body`` (default
``~/.cache/ssomotion/body``), written atomically, keyed by the generator version and spec.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ssomotion.body import skeleton as sk
from ssomotion.body import shapes
from ssomotion.body.shapes import Primitive, evaluate, mesh_sdf, sample_sdf, smooth_and_decimate
from ssomotion.io import save_npz
from ssomotion.paths import cache_dir as cache_root

if TYPE_CHECKING:  # scipy.sparse / scipy.optimize are imported where the mannequin is built, not
    import scipy.sparse  # where a cached one is read (synthesize's start-up)

log = logging.getLogger(__name__)

#: Bump when the generated geometry changes; part of the cache key.
GENERATOR_VERSION = "1"
#: Marker key written into mannequin files (real SMPL-X files never have it).
MARKER_KEY = "ssomotion_mannequin"
#: Where the pelvis joint sits in the rest template (like SMPL-X: not at the origin).
PELVIS_REST = np.array([0.0, -0.35, 0.012])

NUM_SHAPE = 10
NUM_EXPRESSION = 10
SHAPE_NAMES = ("stature", "girth", "leg_length", "shoulder_width", "belly", "arm_length",
               "head_size", "hip_width", "torso_length", "neck_length")  # fmt: skip


@dataclass(frozen=True)
class MannequinSpec:
    """Proportions of a mannequin.

    Attributes:
        height: standing height, soles to crown, metres.
        girth: radial scale of every limb and of the trunk (1 = the default build).
        target_vertices: vertex count after decimation (must stay above 9930).
        spacing: marching-cubes grid step, metres.
    """

    height: float = 1.70
    girth: float = 1.0
    target_vertices: int = 10500
    spacing: float = 0.005

    def key(self) -> str:
        """Cache key: the spec, the generator version and the generator's own source, so a
        changed generator never reuses an old file."""
        h = hashlib.sha1(json.dumps({"version": GENERATOR_VERSION, **asdict(self)}, sort_keys=True).encode())
        for module in (__file__, shapes_module_file()):
            h.update(Path(module).read_bytes())
        return h.hexdigest()[:12]


def shapes_module_file() -> str:
    return shapes.__file__


# --------------------------------------------------------------------------------------
# Skeleton (floor frame: soles at y = 0, pelvis above x = z = 0, for a 1.70 m body)
# --------------------------------------------------------------------------------------

#: Left-side and midline joints, floor frame. Right side = mirror in x.
_BODY_JOINTS_LEFT = {
    "pelvis": (0.0, 0.93, 0.0),
    "left_hip": (0.083, 0.855, 0.004),
    "spine1": (0.0, 1.045, -0.012),
    "left_knee": (0.096, 0.49, 0.008),
    "spine2": (0.0, 1.17, -0.004),
    "left_ankle": (0.104, 0.085, -0.028),
    "spine3": (0.0, 1.225, 0.008),
    "left_foot": (0.112, 0.026, 0.098),
    "neck": (0.0, 1.445, -0.018),
    "left_collar": (0.072, 1.375, -0.012),
    "head": (0.0, 1.53, 0.006),
    "left_shoulder": (0.178, 1.39, -0.018),
    "left_elbow": (0.44, 1.39, -0.026),
    "left_wrist": (0.685, 1.39, -0.016),
    "jaw": (0.0, 1.545, 0.026),
    "left_eye": (0.032, 1.606, 0.091),
}

#: Fingers of the left hand: (name, knuckle offset from the wrist (x, y, z), splay angle
#: towards +z in degrees, three segment lengths, radii at the four joints).
_FINGERS = (
    ("index", (0.094, 0.000, 0.030), 7.0, (0.040, 0.024, 0.020), (0.0098, 0.0090, 0.0080, 0.0070)),
    ("middle", (0.096, 0.000, 0.009), 1.5, (0.045, 0.028, 0.022), (0.0100, 0.0092, 0.0082, 0.0072)),
    ("pinky", (0.085, -0.002, -0.031), -12.0, (0.031, 0.020, 0.018), (0.0085, 0.0076, 0.0068, 0.0060)),
    ("ring", (0.092, -0.001, -0.011), -4.0, (0.042, 0.027, 0.021), (0.0095, 0.0087, 0.0078, 0.0068)),
)
_THUMB = ((0.022, -0.010, 0.026), (0.60, -0.15, 0.75), (0.040, 0.032, 0.027), (0.0150, 0.0115, 0.0100, 0.0085))


def _finger_chain(wrist: np.ndarray, side: float) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple]]:
    """Joint positions of one hand's 15 joints (SMPL-X order), the 10 fingertip points
    (index, middle, pinky, ring, thumb) and segment specs (a, b, ra, rb, joint_offset)."""
    joints, tips, segments = [], [], []
    chains = []
    for name, knuckle, splay, lengths, radii in _FINGERS:
        t = np.radians(splay)
        chains.append((np.array(knuckle), np.array([np.cos(t), 0.0, np.sin(t)]), lengths, radii))
    offset, direction, lengths, radii = _THUMB
    d = np.array(direction) / np.linalg.norm(direction)
    chains.append((np.array(offset), d, lengths, radii))
    for f, (start, u, lengths, radii) in enumerate(chains):
        pts = [start]
        for length in lengths:
            pts.append(pts[-1] + length * u)
        pts = [wrist + np.array([side * p[0], p[1], p[2]]) for p in pts]
        joints.extend(pts[:3])
        tips.append(pts[3] + (pts[3] - pts[2]) / np.linalg.norm(pts[3] - pts[2]) * radii[3])
        for s in range(3):
            segments.append((pts[s], pts[s + 1], radii[s], radii[s + 1], 3 * f + s))
    return joints, tips, segments


def rest_joints_floor(spec: MannequinSpec) -> np.ndarray:
    """The 55 joints (55, 3) in the floor frame, scaled to ``spec.height``."""
    joints = np.zeros((sk.NUM_JOINTS, 3))
    for name, pos in _BODY_JOINTS_LEFT.items():
        joints[sk.joint_index(name)] = pos
        if name.startswith("left_"):
            joints[sk.joint_index("right_" + name[5:])] = (-pos[0], pos[1], pos[2])
    for side, wrist, first in ((1.0, 20, 25), (-1.0, 21, 40)):
        hand, _, _ = _finger_chain(joints[wrist], side)
        joints[first : first + 15] = hand
    return joints * (spec.height / 1.70)


# --------------------------------------------------------------------------------------
# Surface solids
# --------------------------------------------------------------------------------------


def _cone(a, b, ra, rb, joint, blend=0.02) -> Primitive:
    return Primitive("round_cone", dict(a=np.asarray(a, float), b=np.asarray(b, float), ra=float(ra), rb=float(rb)), joint, blend)


def _ellipsoid(center, radii, joint, blend=0.02, labeller=None) -> Primitive:
    return Primitive("ellipsoid", dict(center=np.asarray(center, float), radii=np.asarray(radii, float)), joint, blend, labeller)


def _box(center, half, radius, joint, blend=0.01) -> Primitive:
    return Primitive("round_box", dict(center=np.asarray(center, float), half=np.asarray(half, float), radius=float(radius)), joint, blend)


def _torso_labeller(j: np.ndarray):
    """Trunk points go to pelvis / spine1 / spine2 / spine3 by height (between the joints)."""
    cuts = np.array([0.5 * (j[0, 1] + j[3, 1]), 0.5 * (j[3, 1] + j[6, 1]) + 0.02, 0.5 * (j[6, 1] + j[9, 1])])
    ids = np.array([0, 3, 6, 9])

    def label(p: np.ndarray) -> np.ndarray:
        return ids[np.searchsorted(cuts, p[:, 1])]

    return label


def body_primitives(spec: MannequinSpec) -> tuple[list[Primitive], dict[str, np.ndarray]]:
    """Solids of the body in the floor frame (1.70 m proportions scaled to ``spec.height``)
    and named landmark points (fingertips, toes, heels, nose, eyes, ears, face)."""
    s = spec.height / 1.70
    g = spec.girth
    j = rest_joints_floor(MannequinSpec(height=1.70))
    prims: list[Primitive] = []
    marks: dict[str, np.ndarray] = {}
    torso = _torso_labeller(j)

    # Trunk.
    prims.append(_ellipsoid((0, 0.925, -0.008), (0.160 * g, 0.115, 0.110 * g), 0, 0.03, torso))
    prims.append(_ellipsoid((0, 1.075, -0.002), (0.142 * g, 0.13, 0.104 * g), 3, 0.08, torso))
    prims.append(_ellipsoid((0, 1.265, -0.008), (0.166 * g, 0.16, 0.112 * g), 9, 0.08, torso))
    for x in (1, -1):
        prims.append(_ellipsoid((0.068 * x, 0.885, -0.052), (0.078 * g, 0.088, 0.066 * g), 0, 0.03, torso))
        prims.append(_ellipsoid((0.085 * x, 1.32, 0.02), (0.08 * g, 0.065, 0.07 * g), 9, 0.05, torso))
    # Neck and head.
    prims.append(_cone((0, 1.40, -0.02), (0, 1.56, 0.0), 0.058 * g, 0.05 * g, 12, 0.03))
    prims.append(_ellipsoid((0, 1.59, 0.012), (0.077, 0.11, 0.097), 15, 0.02))
    prims.append(_ellipsoid((0, 1.515, 0.048), (0.052, 0.038, 0.05), 22, 0.025))
    prims.append(_cone((0, 1.588, 0.102), (0, 1.56, 0.118), 0.010, 0.012, 15, 0.012))
    marks["nose"] = np.array([0, 1.56, 0.131])
    for x, side in ((1, "l"), (-1, "r")):
        eye = j[sk.joint_index("left_eye")] * (x, 1, 1)
        prims.append(_ellipsoid(eye, (0.014, 0.011, 0.012), 23 if x > 0 else 24, 0.006))
        marks[f"{side}eye"] = eye + (0, 0, 0.012)
        prims.append(_ellipsoid((0.079 * x, 1.592, 0.0), (0.012, 0.03, 0.02), 15, 0.01))
        marks[f"{side}ear"] = np.array([0.092 * x, 1.592, 0.0])

    for x, side in ((1, "left"), (-1, "right")):
        idx = {n: sk.joint_index(f"{side}_{n}") for n in ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist")}
        p = {n: j[i] for n, i in idx.items()}
        # Legs.
        prims.append(_cone(p["hip"] + (0.004 * x, 0.02, 0), p["knee"], 0.080 * g, 0.052 * g, idx["hip"], 0.04))
        prims.append(_cone(p["knee"], p["ankle"] + (0, 0.01, 0), 0.050 * g, 0.032 * g, idx["knee"], 0.02))
        prims.append(_ellipsoid(p["knee"] + (0.002 * x, -0.15, -0.028), (0.046 * g, 0.11, 0.046 * g), idx["knee"], 0.03))
        # Feet: heel-to-ball body, then toes; soles are cut flat at y = 0.
        heel = np.array([0.104 * x, 0.040, -0.058])
        ball = np.array([0.112 * x, 0.032, 0.11])
        toe = np.array([0.115 * x, 0.024, 0.19])
        prims.append(_cone(heel, ball, 0.042, 0.040, idx["ankle"], 0.03))
        prims.append(_cone(ball - (0, 0.004, 0.02), toe, 0.032, 0.022, idx["foot"], 0.02))
        marks[f"{side[0].upper()}BigToe"] = np.array([0.098 * x, 0.02, 0.215])
        marks[f"{side[0].upper()}SmallToe"] = np.array([0.14 * x, 0.015, 0.17])
        marks[f"{side[0].upper()}Heel"] = np.array([0.104 * x, 0.0, -0.10])
        # Shoulder girdle and arms.
        prims.append(_cone(p["collar"] - (0.02 * x, -0.01, 0), p["shoulder"] + (0, 0.01, 0), 0.052 * g, 0.056 * g, idx["collar"], 0.04))
        prims.append(_cone(p["shoulder"], p["elbow"], 0.050 * g, 0.036 * g, idx["shoulder"], 0.03))
        prims.append(_cone(p["elbow"], p["wrist"], 0.036 * g, 0.025 * g, idx["elbow"], 0.02))
        # Hand: palm box, then finger segments.
        w = p["wrist"]
        prims.append(_box(w + (0.05 * x, -0.003, 0.0), (0.052, 0.014, 0.042), 0.011, idx["wrist"], 0.012))
        _, tips, segments = _finger_chain(w, float(x))
        first = 25 if x > 0 else 40
        for a, b, ra, rb, off in segments:
            prims.append(_cone(a, b, ra, rb, first + off, 0.004 if off % 3 else 0.008))
        for name, tip in zip(("index", "middle", "pinky", "ring", "thumb"), tips):
            marks[f"{side[0]}{name}"] = tip

    return [_scaled(pr, s) for pr in prims], {k: v * s for k, v in marks.items()}


def _scaled(prim: Primitive, s: float) -> Primitive:
    """``prim`` scaled by ``s`` about the floor-frame origin."""
    if s == 1.0:
        return prim
    params = {}
    for key, value in prim.params.items():
        params[key] = value if key == "rotation" else np.asarray(value) * s if np.ndim(value) else value * s
    return Primitive(prim.kind, params, prim.joint, prim.blend * s, None if prim.labeller is None else _ScaledLabeller(prim.labeller, s))


@dataclass(frozen=True)
class _ScaledLabeller:
    """A labeller for a body scaled by ``scale``: label the point in the unscaled body."""

    labeller: object
    scale: float

    def __call__(self, p: np.ndarray) -> np.ndarray:
        return self.labeller(p / self.scale)


# --------------------------------------------------------------------------------------
# Rig: skinning weights, joint regressor, smplx vertex ids, face landmarks
# --------------------------------------------------------------------------------------

#: Diffusion length of the skinning weights (m) for the vertices each joint drives.
_BLEND_LENGTH = {
    "pelvis": 0.04, "spine1": 0.07, "spine2": 0.07, "spine3": 0.07, "neck": 0.035, "head": 0.03,
    "hip": 0.035, "knee": 0.05, "ankle": 0.03, "foot": 0.02, "collar": 0.05, "shoulder": 0.05,
    "elbow": 0.04, "wrist": 0.022, "jaw": 0.015, "eye": 0.004,
}  # fmt: skip
_FINGER_BLEND_LENGTH = 0.007


def blend_lengths() -> np.ndarray:
    """(55,) diffusion length of each joint's skinning weights, metres (1.70 m body)."""
    out = np.full(sk.NUM_JOINTS, _FINGER_BLEND_LENGTH)
    for i, name in enumerate(sk.JOINT_NAMES[:25]):
        out[i] = _BLEND_LENGTH[name.split("_")[-1]]
    return out


def vertex_labels(vertices: np.ndarray, primitives: list[Primitive]) -> np.ndarray:
    """(V,) joint of the solid nearest to each vertex."""
    nearest = np.argmin(evaluate(primitives, vertices), axis=1)
    labels = np.empty(len(vertices), dtype=np.int64)
    for p, prim in enumerate(primitives):
        sel = nearest == p
        if sel.any():
            labels[sel] = prim.labels(vertices[sel])
    return labels


def _cotangent_stiffness(vertices: np.ndarray, faces: np.ndarray, edge_scale: np.ndarray, edge_allowed) -> scipy.sparse.csr_matrix:
    """Cotangent Laplacian ``K`` (V, V) with positive weights (cotangents floored at 0.05),
    each edge scaled by the smaller ``edge_scale`` (V,) of its ends and dropped where
    ``edge_allowed(i, j)`` is False."""
    import scipy.sparse

    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3], faces[:, k]
        u, w = vertices[i] - vertices[o], vertices[j] - vertices[o]
        cot = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(np.cross(u, w), axis=1), 1e-12)
        weight = 0.5 * np.maximum(cot, 0.05) * np.minimum(edge_scale[i], edge_scale[j]) * edge_allowed(i, j)
        rows += [i, j]
        cols += [j, i]
        vals += [weight, weight]
    n = len(vertices)
    off = scipy.sparse.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    return scipy.sparse.diags(np.asarray(off.sum(axis=1)).ravel()) - off


def label_adjacency() -> np.ndarray:
    """(55, 55) which joint labels may blend across a shared border: the same joint, parent
    and child, and the three children of spine3 (neck, collars). Blocking the rest keeps
    the two thighs, or two fingers, from leaking weight into each other."""
    adj = np.eye(sk.NUM_JOINTS, dtype=bool)
    for child in range(1, sk.NUM_JOINTS):
        adj[child, sk.PARENTS[child]] = adj[sk.PARENTS[child], child] = True
    shoulders = [12, 13, 14]
    adj[np.ix_(shoulders, shoulders)] = True
    return adj


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) one third of the area of the faces around each vertex (lumped mass)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return np.bincount(faces.ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(vertices))


def skinning_weights(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, lengths: np.ndarray, prune: float = 1e-3) -> np.ndarray:
    """Smooth skinning weights (V, 55): one-hot ``labels`` diffused over the surface.

    Solves ``(M + K_kappa) W = M W0`` (screened heat diffusion): ``M`` lumped vertex areas,
    ``K_kappa`` the cotangent Laplacian with each edge scaled by ``lengths[label]**2``, so
    every label boundary blends over about its joint's length (only between labels that
    :func:`label_adjacency` allows). Weights below ``prune`` are
    dropped and rows renormalised to sum to 1.
    """
    import scipy.sparse
    import scipy.sparse.linalg

    mass = vertex_areas(vertices, faces)
    adjacency = label_adjacency()
    stiffness = _cotangent_stiffness(vertices, faces, lengths[labels] ** 2, lambda i, j: adjacency[labels[i], labels[j]])
    system = (scipy.sparse.diags(mass) + stiffness).tocsc()
    one_hot = np.zeros((len(vertices), sk.NUM_JOINTS))
    one_hot[np.arange(len(vertices)), labels] = 1.0
    weights = scipy.sparse.linalg.splu(system).solve(mass[:, None] * one_hot)
    weights[weights < prune] = 0.0
    return weights / weights.sum(axis=1, keepdims=True)


def regress_joint(vertices: np.ndarray, target: np.ndarray, sigma: float = 0.02) -> np.ndarray:
    """Non-negative weights (V,) summing to 1 over the vertices around ``target`` whose
    weighted mean is ``target`` (to < 0.1 mm where the surrounding shell allows)."""
    import scipy.optimize

    dist = np.linalg.norm(vertices - target, axis=1)
    radius = 1.5 * dist.min() + 0.01
    for _ in range(6):
        cand = np.flatnonzero(dist < radius)
        prior = np.exp(-0.5 * ((dist[cand] - dist.min()) / sigma) ** 2)
        prior /= prior.sum()
        lam, mu = 100.0, 0.05
        a = np.vstack([lam * vertices[cand].T, lam * np.ones((1, len(cand))), mu * np.eye(len(cand))])
        b = np.concatenate([lam * target, [lam], mu * prior])
        w, _ = scipy.optimize.nnls(a, b, maxiter=50 * len(cand))
        w /= w.sum()
        if np.linalg.norm(w @ vertices[cand] - target) < 1e-4:
            break
        radius *= 1.5
    out = np.zeros(len(vertices))
    out[cand] = w
    return out


def joint_regressor(vertices: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(55, V) regressor with ``J_regressor @ vertices ~= joints`` (rows >= 0, sum 1)."""
    return np.stack([regress_joint(vertices, j) for j in joints])


def place_vertex_ids(vertices: np.ndarray, faces: np.ndarray, targets: dict[int, np.ndarray]) -> np.ndarray:
    """A vertex permutation ``order`` (new index -> old index) that puts, for each
    ``new_id: point`` in ``targets``, the vertex nearest to ``point`` at index ``new_id``."""
    order = np.arange(len(vertices))
    where = np.arange(len(vertices))  # old index -> new index
    taken = np.zeros(len(vertices), dtype=bool)
    for new_id, point in sorted(targets.items()):
        dist = np.linalg.norm(vertices - point, axis=1)
        dist[taken] = np.inf
        old = int(np.argmin(dist))
        taken[old] = True
        p = where[old]
        displaced = order[new_id]
        order[new_id], order[p] = old, displaced
        where[old], where[displaced] = new_id, p
    return order


def face_landmark_points(joints: np.ndarray) -> np.ndarray:
    """51 face landmarks (iBUG 68 without the jaw contour: brows, nose, eyes, mouth) as
    (x, y) on the face plane, floor frame, (51, 2)."""
    eye_y = joints[sk.joint_index("left_eye"), 1]
    brow = [(x, eye_y + 0.024 + 0.006 * np.cos(np.pi * (x - 0.033) / 0.05)) for x in np.linspace(-0.056, -0.012, 5)]
    brow += [(-x, y) for x, y in reversed(brow)]
    bridge = [(0.0, eye_y - 0.012 * k) for k in range(4)]
    nostrils = [(x, eye_y - 0.05 + 0.004 * (abs(x) > 0.01)) for x in np.linspace(-0.017, 0.017, 5)]
    eyes = [(cx - 0.013 * np.cos(t), eye_y + 0.0055 * np.sin(t)) for cx in (-0.032, 0.032) for t in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
    mouth_y = eye_y - 0.087
    outer = [(-0.025 * np.cos(t), mouth_y + 0.010 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    inner = [(-0.017 * np.cos(t), mouth_y + 0.004 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    return np.array(brow + bridge + nostrils + eyes + outer + inner)


def face_landmarks(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``lmk_faces_idx`` (51,) and ``lmk_bary_coords`` (51, 3): the face landmarks
    projected onto the front of the head."""
    import trimesh

    xy = face_landmark_points(joints)
    origins = np.column_stack([xy, np.full(len(xy), 1.0)])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    hit_faces = np.empty(len(xy), dtype=np.int64)
    hits = np.empty((len(xy), 3))
    for k, origin in enumerate(origins):
        locs, _, tri = mesh.ray.intersects_location([origin], [[0.0, 0.0, -1.0]], multiple_hits=True)
        first = int(np.argmax(locs[:, 2]))
        hit_faces[k], hits[k] = tri[first], locs[first]
    bary = trimesh.triangles.points_to_barycentric(vertices[faces[hit_faces]], hits)
    return hit_faces, np.clip(bary, 0.0, 1.0) / np.clip(bary, 0.0, 1.0).sum(axis=1, keepdims=True)


# --------------------------------------------------------------------------------------
# Shape directions
# --------------------------------------------------------------------------------------


def bone_segments(joints: np.ndarray, marks: dict[str, np.ndarray], height: float) -> np.ndarray:
    """(55, 2, 3) the axis segment of the body part each joint drives (floor frame)."""
    j = joints
    end = {i: j[i] for i in range(sk.NUM_JOINTS)}
    for child in range(1, sk.NUM_JOINTS):
        parent = int(sk.PARENTS[child])
        if parent in (0, 9, 20, 21, 15):
            continue  # several children: set below
        end[parent] = j[child]
    end[0] = j[3]
    end[9] = j[12]
    end[15] = np.array([0.0, height, j[15, 2]])
    for side, wrist in (("l", 20), ("r", 21)):
        end[wrist] = j[sk.joint_index(("left" if side == "l" else "right") + "_middle1")]
        for f, name in enumerate(("index", "middle", "pinky", "ring", "thumb")):
            end[(25 if side == "l" else 40) + 3 * f + 2] = marks[side + name]
    end[10] = 0.5 * (marks["LBigToe"] + marks["LSmallToe"])
    end[11] = 0.5 * (marks["RBigToe"] + marks["RSmallToe"])
    end[22] = j[22] + np.array([0.0, -0.03, 0.07]) * height / 1.70
    return np.stack([np.stack([j[i], end[i]]) for i in range(sk.NUM_JOINTS)])


def _closest_on_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(V, 55, 3) closest point of each segment to each point."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.einsum("vjk,jk->vj", points[:, None] - a[None], ab) / np.maximum((ab * ab).sum(-1), 1e-12)
    return a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]


def shape_directions(vertices: np.ndarray, weights: np.ndarray, joints: np.ndarray, segments: np.ndarray, height: float) -> np.ndarray:
    """(V, 3, 10) the shape directions (see module docstring), floor frame, metres per unit.

    Every direction is a displacement field on the rest vertices, so joints regressed from
    the shaped mesh follow it.
    """
    v = vertices
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    side = np.sign(x)

    def w_of(*keys: str) -> np.ndarray:
        """(V,) total weight of the joints whose names contain any of ``keys``."""
        return weights[:, [i for i, n in enumerate(sk.JOINT_NAMES) if any(k in n for k in keys)]].sum(1)

    dirs = np.zeros((len(v), 3, NUM_SHAPE))
    floor_point = np.array([0.0, 0.0, joints[0, 2]])
    # 0 stature: 4 % uniform scale about the floor point below the pelvis.
    dirs[:, :, 0] = 0.04 * (v - floor_point)
    # 1 girth: 6 % radial growth about each part's bone axis (none for feet and eyes).
    gain = np.full(sk.NUM_JOINTS, 0.06)
    gain[[7, 8, 10, 11, 23, 24]] = 0.0
    gain[25:] = 0.03
    radial = v[:, None] - _closest_on_segments(v, segments)
    dirs[:, :, 1] = np.einsum("vj,j,vjk->vk", weights, gain, radial)
    # 2 leg length: legs stretch 4 %, everything above the hips rides up.
    hip_y = joints[1, 1]
    dirs[:, 1, 2] = 0.04 * np.clip(y, 0.0, hip_y)
    # 3 shoulder width: arms move 2.5 cm outwards, the collars half as much.
    dirs[:, 0, 3] = 0.025 * side * (w_of("shoulder", "elbow", "wrist", "index", "middle", "ring", "pinky", "thumb") + 0.5 * w_of("collar"))
    # 4 belly: the front of the abdomen bulges by up to 3 cm.
    belly = np.exp(-(((y - joints[3, 1] - 0.02 * height / 1.7) / (0.09 * height / 1.7)) ** 2)) * np.exp(-((x / (0.12 * height / 1.7)) ** 2))
    dirs[:, 2, 4] = 0.03 * belly * np.clip((z - joints[3, 2]) / (0.1 * height / 1.7), 0.0, 1.0) * w_of("pelvis", "spine")
    # 5 arm length: arms stretch 5 % outwards from the shoulders (T-pose arms lie along x).
    sh_x = joints[16, 0]
    dirs[:, 0, 5] = 0.05 * side * np.maximum(np.abs(x) - sh_x, 0.0) * w_of("shoulder", "elbow", "wrist", "index", "middle", "ring", "pinky", "thumb")
    # 6 head size: 6 % scale of the head about the head joint.
    dirs[:, :, 6] = 0.06 * (v - joints[15]) * w_of("head", "jaw", "eye")[:, None]
    # 7 hip width: legs move 1.5 cm outwards, the pelvis widens 8 %.
    dirs[:, 0, 7] = 0.015 * side * w_of("hip", "knee", "ankle", "foot") + 0.08 * x * w_of("pelvis")
    # 8 torso length: the trunk above the pelvis stretches 5 %.
    dirs[:, 1, 8] = 0.05 * np.clip(y - joints[0, 1], 0.0, joints[12, 1] - joints[0, 1])
    # 9 neck length: the neck stretches 15 %.
    dirs[:, 1, 9] = 0.15 * np.clip(y - joints[12, 1], 0.0, joints[15, 1] - joints[12, 1])
    return dirs


# --------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------


def _permute(order: np.ndarray, vertices: np.ndarray, faces: np.ndarray, *per_vertex: np.ndarray):
    """Apply the vertex permutation ``order`` (new -> old) to vertices, faces and arrays."""
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    return (vertices[order], inverse[faces], *(a[order] for a in per_vertex))


def build_mannequin(spec: MannequinSpec = MannequinSpec()) -> dict[str, np.ndarray]:
    """Generate the mannequin: a dict of the arrays of a SMPL-X ``.npz`` file."""
    from smplx.vertex_ids import vertex_ids

    prims, marks = body_primitives(spec)
    bounds = np.stack([np.min([p.bounds()[0] for p in prims], 0), np.max([p.bounds()[1] for p in prims], 0)])
    grid = sample_sdf(prims, bounds, spec.spacing, floor_y=0.0)
    vertices, faces = smooth_and_decimate(*mesh_sdf(grid), spec.target_vertices)
    if len(vertices) <= max(vertex_ids["smplx"].values()):
        raise ValueError(f"mannequin has {len(vertices)} vertices; smplx needs more than {max(vertex_ids['smplx'].values())}")

    targets = {vid: marks[name] for name, vid in vertex_ids["smplx"].items()}
    order = place_vertex_ids(vertices, faces, targets)
    vertices, faces = _permute(order, vertices, faces)

    joints = rest_joints_floor(spec)
    labels = vertex_labels(vertices, prims)
    weights = skinning_weights(vertices, faces, labels, blend_lengths() * spec.height / 1.70)
    regressor = joint_regressor(vertices, joints)
    lmk_faces, lmk_bary = face_landmarks(vertices, faces, joints)
    shapes = shape_directions(vertices, weights, joints, bone_segments(joints, marks, spec.height), spec.height)

    shift = PELVIS_REST - joints[0]
    v_template = vertices + shift
    n = len(v_template)
    shapedirs = np.concatenate([shapes, np.zeros((n, 3, NUM_EXPRESSION))], axis=2)
    info = {"generator": f"ssomotion mannequin v{GENERATOR_VERSION}", "spec": asdict(spec), "not_smplx": True}
    return {
        "v_template": v_template.astype(np.float32),
        "f": faces.astype(np.int32),
        "shapedirs": shapedirs.astype(np.float32),
        "posedirs": np.zeros((n, 3, 9 * (sk.NUM_JOINTS - 1)), dtype=np.float32),
        "J_regressor": regressor.astype(np.float32),
        "weights": weights.astype(np.float32),
        "kintree_table": np.stack([sk.PARENTS, np.arange(sk.NUM_JOINTS)]).astype(np.int64),
        "hands_componentsl": np.eye(45, dtype=np.float32),
        "hands_componentsr": np.eye(45, dtype=np.float32),
        "hands_meanl": np.zeros(45, dtype=np.float32),
        "hands_meanr": np.zeros(45, dtype=np.float32),
        "lmk_faces_idx": lmk_faces.astype(np.int64),
        "lmk_bary_coords": lmk_bary.astype(np.float32),
        "part_labels": labels.astype(np.int16),
        MARKER_KEY: np.array(json.dumps(info)),
    }


def write_mannequin(path: str | Path, spec: MannequinSpec = MannequinSpec()) -> Path:
    """Generate a mannequin and write it (atomically) as a SMPL-X ``.npz`` at ``path``."""
    return save_npz(path, **build_mannequin(spec))


def cache_dir() -> Path:
    """``$SSOMOTION_CACHE/body``, default ``~/.cache/ssomotion/body``."""
    return cache_root("body")


def mannequin_path(spec: MannequinSpec = MannequinSpec()) -> Path:
    """Path of the cached mannequin file for ``spec``, generated on first use."""
    path = cache_dir() / f"mannequin-v{GENERATOR_VERSION}-{spec.key()}.npz"
    if not path.exists():
        log.info("generating the built-in mannequin into %s (once)", path)
        write_mannequin(path, spec)
    return path


def is_mannequin_file(data) -> bool:
    """True when a loaded ``.npz`` was written by :func:`write_mannequin`."""
    return MARKER_KEY in getattr(data, "files", data)

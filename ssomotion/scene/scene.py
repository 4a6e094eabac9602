"""The :class:`Scene` value type: a labelled, coloured triangle mesh in world coordinates."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.semantics.vocab import GLOBAL, Vocabulary

if TYPE_CHECKING:  # imported by to_trimesh (its import costs 0.7 s)
    import trimesh


@dataclass(frozen=True)
class SceneObject:
    """One object instance of a scene (procedural rooms and Replica have them).

    Attributes:
        instance: instance id (matches ``Scene.instance_ids``).
        category: furniture category (``chair``, ``sofa``, ...) or dataset class name.
        label: global label id.
        bbox: ``(2, 3) float64`` axis-aligned world bounds [min, max], metres.
        yaw: rotation about +z of the object's front (+y in its own frame), radians.
        surfaces: annotated support surfaces, e.g. ``{"kind": "seat", "height": 0.45,
            "polygon": [[x, y], ...], "front": [fx, fy]}`` (world coordinates, metres).
    """

    instance: int
    category: str
    label: int
    bbox: np.ndarray
    yaw: float = 0.0
    surfaces: tuple[dict[str, Any], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {
            "instance": int(self.instance),
            "category": self.category,
            "label": int(self.label),
            "label_name": GLOBAL.names[self.label],
            "bbox": np.asarray(self.bbox, dtype=float).tolist(),
            "yaw": float(self.yaw),
            "surfaces": list(self.surfaces),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "SceneObject":
        return cls(
            instance=int(d["instance"]),
            category=str(d["category"]),
            label=int(d["label"]),
            bbox=np.asarray(d["bbox"], dtype=float),
            yaw=float(d.get("yaw", 0.0)),
            surfaces=tuple(d.get("surfaces", ())),
        )


@dataclass(frozen=True)
class Scene:
    """A triangle mesh with colours and semantic labels. World frame: Z up, metres.

    Attributes:
        name: scene name (file stem or generator id).
        vertices: ``(V, 3) float64`` world coordinates, metres.
        faces: ``(F, 3) int64`` vertex indices.
        colors: ``(V, 3) uint8`` per-vertex RGB.
        labels: ``(V,) int32`` per-vertex label ids into ``vocabulary`` (per-face labels
            are given as ``face_labels`` instead; one of the two is set).
        face_labels: ``(F,) int32`` per-face label ids, or ``None``.
        instance_ids: ``(V,)`` or ``(F,)`` int32 instance ids (-1 = none), or ``None``.
        vocabulary: the label vocabulary (always the global one after loading).
        objects: object instances with categories, boxes and support surfaces.
        source: where the scene came from (path or generator description).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    labels: np.ndarray | None = None
    face_labels: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    vocabulary: Vocabulary = GLOBAL
    objects: tuple[SceneObject, ...] = ()
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v, f = np.asarray(self.vertices), np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueRangeError(f"scene {self.name!r}: vertices must be (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ValueRangeError(f"scene {self.name!r}: faces must be a non-empty (F, 3) array, got {f.shape}")
        if not np.isfinite(v).all():
            raise ValueRangeError(f"scene {self.name!r}: vertices contain NaN or infinite values")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueRangeError(f"scene {self.name!r}: face indices out of range [0, {len(v) - 1}]")
        if (self.labels is None) == (self.face_labels is None):
            raise ValueRangeError(f"scene {self.name!r}: give exactly one of per-vertex or per-face labels")
        if self.labels is not None:
            if len(self.labels) != len(v):
                raise ValueRangeError(f"scene {self.name!r}: {len(self.labels)} vertex labels for {len(v)} vertices")
            self.vocabulary.check_ids(self.labels, f"scene {self.name!r} vertex labels")
        if self.face_labels is not None:
            if len(self.face_labels) != len(f):
                raise ValueRangeError(f"scene {self.name!r}: {len(self.face_labels)} face labels for {len(f)} faces")
            self.vocabulary.check_ids(self.face_labels, f"scene {self.name!r} face labels")
        if np.asarray(self.colors).shape != v.shape:
            raise ValueRangeError(f"scene {self.name!r}: colors must be (V, 3) uint8 like the vertices")

    # ------------------------------------------------------------------ views
    @property
    def bounds(self) -> np.ndarray:
        """``(2, 3)`` axis-aligned bounds [min, max] in metres."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    def vertex_labels(self) -> np.ndarray:
        """``(V,) int32`` per-vertex labels (per-face labels spread to their vertices by majority-free
        first-come assignment; use :meth:`face_label_array` where exact per-face labels matter)."""
        if self.labels is not None:
            return np.asarray(self.labels, dtype=np.int32)
        out = np.zeros(len(self.vertices), dtype=np.int32)
        out[self.faces.reshape(-1)] = np.repeat(self.face_labels, 3)
        return out

    def face_label_array(self) -> np.ndarray:
        """``(F,) int32`` per-face labels (per-vertex labels: the label of the face's first vertex
        where its vertices agree, else the majority of its three vertices)."""
        if self.face_labels is not None:
            return np.asarray(self.face_labels, dtype=np.int32)
        lv = np.asarray(self.labels)[self.faces]  # (F, 3)
        a, b, c = lv[:, 0], lv[:, 1], lv[:, 2]
        return np.where((b == c) & (a != b), b, a).astype(np.int32)

    def to_trimesh(self) -> trimesh.Trimesh:
        import trimesh

        colors = np.concatenate([self.colors, np.full((len(self.colors), 1), 255, np.uint8)], axis=1)
        return trimesh.Trimesh(self.vertices, self.faces, vertex_colors=colors, process=False)

    def object(self, instance: int) -> SceneObject:
        for o in self.objects:
            if o.instance == instance:
                return o
        raise ValueRangeError(f"scene {self.name!r} has no object with instance id {instance}")

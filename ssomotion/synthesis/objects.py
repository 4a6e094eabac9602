"""The objects of a scene an instruction can name, and finding them by name.

Objects come from the scene's instances (procedural rooms, Replica: ``Scene.objects``) or,
when a scene has only labels (PROX-E, SSO files), from the connected components of its
semantic occupancy per label (:func:`objects_from_occupancy`; category = the label's name,
bbox from the voxels). Structural classes (walls, floor, ceiling, ...) are never objects.

Names match in tiers (:meth:`ObjectCatalog.candidates`): the object's category
(``armchair``, ``coffee_table``), then its label's name in the global vocabulary
(``chair``, ``table``), then the synonyms of :data:`SYNONYMS` (``couch`` -> sofa,
``seat`` -> any seating), each also for the singular and for the phrase without its
leading words (``wooden chair`` -> ``chair``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from types import MappingProxyType
from typing import Iterable, Mapping, Sequence

import numpy as np

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.analysis import label_components
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.semantics.groups import STRUCTURE_CLASSES
from ssomotion.semantics.vocab import GLOBAL, normalise_name

#: Classes that are part of the room, not objects to walk to or interact with (normalised).
STRUCTURE: frozenset[str] = frozenset(normalise_name(n) for n in STRUCTURE_CLASSES)

#: Query word -> names (categories or label names, normalised) it stands for.
SYNONYMS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "couch": ("sofa",), "settee": ("sofa",), "loveseat": ("sofa",), "love_seat": ("sofa",),
    "armchair": ("armchair", "chair"), "arm_chair": ("armchair", "chair"),
    "chair": ("chair", "armchair", "seating"),
    "seat": ("chair", "armchair", "stool", "seating", "bench", "sofa"),
    "stool": ("stool",), "bench": ("bench",),
    "mattress": ("bed",),
    "table": ("table", "dining_table", "coffee_table", "desk"),
    "bookshelf": ("bookshelf", "shelves", "shelf", "shelving"), "bookcase": ("bookshelf", "shelves", "shelf", "shelving"),
    "shelf": ("shelf", "shelves", "bookshelf", "shelving"), "shelves": ("shelves", "shelf", "bookshelf", "shelving"),
    "cupboard": ("cabinet", "wardrobe", "wall_cabinet", "base_cabinet"), "closet": ("wardrobe", "cabinet"),
    "dresser": ("dresser", "chest_of_drawers"), "drawers": ("chest_of_drawers", "dresser"),
    "tv": ("television", "tv_monitor", "tv_screen"), "television": ("television", "tv_monitor", "tv_screen"),
    "fridge": ("refrigerator",), "bedside_table": ("nightstand",), "night_stand": ("nightstand",),
    "plant": ("plant", "indoor_plant"), "lamp": ("lamp", "lighting"), "light": ("lighting", "lamp"),
    "computer": ("desktop_computer", "laptop", "monitor"), "screen": ("monitor", "tv_screen", "television"),
})  # fmt: skip


@dataclass(frozen=True)
class ComponentConfig:
    """Objects from SSO components (*ours*).

    Attributes:
        min_voxels: components with fewer voxels are dropped (noise, fragments).
        connectivity: 1 (faces), 2 (edges) or 3 (corners): neighbourhood of
            ``scipy.ndimage.label`` in 3-D.
    """

    min_voxels: int = 40
    connectivity: int = 3


def is_structure(obj: SceneObject) -> bool:
    return normalise_name(GLOBAL.names[obj.label]) in STRUCTURE or normalise_name(obj.category) in STRUCTURE


def objects_from_occupancy(occ: SceneOccupancy, config: ComponentConfig = ComponentConfig()) -> tuple[SceneObject, ...]:
    """One :class:`SceneObject` per connected component of each non-structural label.

    Components are taken on the label's voxels
    (:func:`~ssomotion.occupancy.analysis.label_components`); instance ids run 1, 2, ... by label id, then by size (largest first).
    ``bbox`` is the ``(2, 3)`` world box of the component's voxels (their outer faces),
    ``yaw`` 0 and no annotated surfaces.
    """
    out: list[SceneObject] = []
    for label in np.unique(occ.label):
        name = GLOBAL.names[int(label)]
        if normalise_name(name) in STRUCTURE:
            continue
        idx, ids, sizes = label_components(occ, int(label), config.connectivity)
        for c in sorted(range(1, len(sizes)), key=lambda c: -sizes[c]):
            if sizes[c] < config.min_voxels:
                continue
            vox = idx[ids == c]
            bbox = np.stack([occ.min_bound + vox.min(0) * occ.voxel_size, occ.min_bound + (vox.max(0) + 1) * occ.voxel_size])
            out.append(SceneObject(instance=len(out) + 1, category=name, label=int(label), bbox=bbox))
    return tuple(out)


def box_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Horizontal gap between two ``(2, 3)`` boxes (0 when their footprints overlap), metres."""
    d = np.maximum(0.0, np.maximum(a[0, :2] - b[1, :2], b[0, :2] - a[1, :2]))
    return float(np.hypot(*d))


def point_gap(box: np.ndarray, xy: Sequence[float]) -> float:
    """Horizontal distance from ``xy`` to a ``(2, 3)`` box's footprint (0 inside), metres."""
    p = np.asarray(xy, float)[:2]
    d = np.maximum(0.0, np.maximum(box[0, :2] - p, p - box[1, :2]))
    return float(np.hypot(*d))


def center_xy(obj: SceneObject) -> np.ndarray:
    """``(2,)`` centre of an object's footprint box, metres."""
    return np.asarray(obj.bbox, float)[:, :2].mean(0)


def _singular(word: str) -> str:
    for suffix, repl in (("ies", "y"), ("ves", "f"), ("ches", "ch"), ("shes", "sh"), ("ses", "s"), ("s", "")):
        if word.endswith(suffix) and len(word) > len(suffix) + 2:
            return word[: -len(suffix)] + repl
    return word


class ObjectCatalog:
    """The named objects of one scene.

    Args:
        objects: the scene's objects (structural ones are dropped).
        scene_name: used in error messages.
    """

    def __init__(self, objects: Iterable[SceneObject], scene_name: str = "scene"):
        self.objects: tuple[SceneObject, ...] = tuple(o for o in objects if not is_structure(o))
        self.scene_name = scene_name
        self._by_id = {o.instance: o for o in self.objects}

    @classmethod
    def build(cls, scene: Scene | None = None, occ: SceneOccupancy | None = None,
              config: ComponentConfig = ComponentConfig()) -> "ObjectCatalog":
        """From ``scene.objects`` when the scene has any, else from the SSO's components."""
        if scene is not None and scene.objects:
            return cls(scene.objects, scene.name)
        if occ is None:
            raise SSOMotionError("object catalog: the scene has no object instances and no occupancy was given to find them in")
        return cls(objects_from_occupancy(occ, config), scene.name if scene is not None else (occ.name or "scene"))

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self):
        return iter(self.objects)

    def get(self, instance: int) -> SceneObject:
        try:
            return self._by_id[int(instance)]
        except KeyError:
            raise SSOMotionError(f"{self.scene_name} has no object #{instance}; it has {self.describe()}") from None

    def describe(self) -> str:
        """``armchair (#3, #4), bed (#6), ...``: every object by category."""
        if not self.objects:
            return "no objects"
        groups: dict[str, list[int]] = {}
        for o in self.objects:
            groups.setdefault(o.category.replace("_", " "), []).append(o.instance)
        return ", ".join(f"{c} ({', '.join(f'#{i}' for i in ids)})" for c, ids in sorted(groups.items()))

    # ------------------------------------------------------------------ names
    def candidates(self, name: str, broad: bool = False) -> list[SceneObject]:
        """Objects ``name`` can mean: those of the first tier that matches (see the module),
        or with ``broad`` those of every tier (for ``X near Y``, where the reference decides)."""
        words = [w for w in re.split(r"[\s_]+", normalise_name(name)) if w]
        for start in range(len(words)):
            phrase = "_".join(words[start:])
            for q in dict.fromkeys((phrase, "_".join(words[start:-1] + [_singular(words[-1])]))):
                found = self._match(q, broad)
                if found:
                    return found
        return []

    def _match(self, q: str, broad: bool) -> list[SceneObject]:
        tiers = (
            lambda o: normalise_name(o.category) == q,
            lambda o: normalise_name(GLOBAL.names[o.label]) == q,
            lambda o: bool({normalise_name(o.category), normalise_name(GLOBAL.names[o.label])} & set(SYNONYMS.get(q, ()))),
        )
        if broad:
            return [o for o in self.objects if any(t(o) for t in tiers)]
        for tier in tiers:
            found = [o for o in self.objects if tier(o)]
            if found:
                return found
        return []

    def find(self, name: str, near: str | SceneObject | None = None, origin_xy: Sequence[float] | None = None) -> SceneObject:
        """The object called ``name``; among several, the one closest to ``near`` (an object
        or a name: the closest pair wins; ``name`` then matches across all tiers, so "the
        chair near the coffee table" finds an armchair), else closest to ``origin_xy``, else
        the lowest id.

        Raises :class:`SSOMotionError` listing the scene's objects when nothing matches.
        """
        cands = self.candidates(name, broad=near is not None)
        if not cands:
            raise SSOMotionError(f"{self.scene_name} has no {name!r}; it has {self.describe()}")
        if near is not None:
            refs = [near] if isinstance(near, SceneObject) else self.candidates(near)
            if not refs:
                raise SSOMotionError(f"{self.scene_name} has no {near!r} (named as the reference of {name!r}); it has {self.describe()}")
            refs = [r for r in refs if r.instance not in {c.instance for c in cands}] or refs

            def key(o: SceneObject):
                return min((box_gap(o.bbox, r.bbox), round(float(np.linalg.norm(center_xy(o) - center_xy(r))), 2)) for r in refs)
        elif origin_xy is not None:
            def key(o: SceneObject):
                return (round(point_gap(o.bbox, origin_xy), 2), round(float(np.linalg.norm(center_xy(o) - np.asarray(origin_xy)[:2])), 2))
        else:
            def key(o: SceneObject):
                return ()
        return min(cands, key=lambda o: (key(o), o.instance))

"""Scene objects: from instances, from SSO components, found by name."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy import SceneOccupancy, voxelize
from ssomotion.scene.rooms import demo_room
from ssomotion.scene.scene import SceneObject
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.objects import ComponentConfig, ObjectCatalog, box_gap, objects_from_occupancy


@lru_cache(maxsize=1)
def demo():
    scene = demo_room()
    return scene, voxelize(scene)


def test_catalog_from_scene_instances():
    scene, occ = demo()
    c = ObjectCatalog.build(scene, occ)
    assert [o.instance for o in c] == list(range(1, 13))
    assert c.get(6).category == "bed"
    with pytest.raises(SSOMotionError, match="no object #0"):
        c.get(0)


def test_structural_objects_are_dropped():
    wall = SceneObject(1, "wall", GLOBAL.id_of("wall"), np.zeros((2, 3)))
    floor = SceneObject(2, "floor", GLOBAL.id_of("floor"), np.zeros((2, 3)))
    chair = SceneObject(3, "chair", GLOBAL.id_of("chair"), np.zeros((2, 3)))
    assert [o.instance for o in ObjectCatalog([wall, floor, chair])] == [3]


def test_sso_components_match_the_furniture():
    scene, occ = demo()
    found = objects_from_occupancy(occ)
    names = sorted(o.category for o in found)
    assert names == sorted(["bed", "cabinet", "sofa", "shelves", "table", "table"] + ["chair"] * 6)
    for truth in scene.objects:
        best = min(found, key=lambda o: np.abs(o.bbox - truth.bbox).max())
        # voxel boxes: up to a voxel and a half off (voxel faces, the floor layer below z = 0)
        assert np.abs(best.bbox - truth.bbox).max() <= 1.5 * occ.voxel_size + 1e-9, truth.category
        assert best.label == truth.label
    assert [o.instance for o in found] == list(range(1, len(found) + 1))


def test_tiny_components_are_dropped():
    lamp = GLOBAL.id_of("lamp")
    idx = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]] + [[10 + i, 10 + j, k] for i in range(4) for j in range(4) for k in range(4)])
    occ = SceneOccupancy.from_voxels(idx, np.zeros_like(idx), np.full(len(idx), lamp), 0.04, np.zeros(3), np.array([20, 20, 10]))
    found = objects_from_occupancy(occ, ComponentConfig(min_voxels=10))
    assert len(found) == 1 and found[0].category == "lamp"
    np.testing.assert_allclose(found[0].bbox, [[0.4, 0.4, 0.0], [0.56, 0.56, 0.16]])
    assert len(objects_from_occupancy(occ, ComponentConfig(min_voxels=2))) == 2


def test_catalog_needs_instances_or_occupancy():
    scene, _ = demo()
    bare = type(scene)(scene.name, scene.vertices, scene.faces, scene.colors, labels=scene.labels)
    with pytest.raises(SSOMotionError, match="no object instances"):
        ObjectCatalog.build(bare)


def test_find_describes_and_chooses():
    scene, occ = demo()
    c = ObjectCatalog.build(None, occ)
    assert "sofa (#" in c.describe() and "chair (#" in c.describe()
    sofa = c.find("couch")
    assert sofa.category == "sofa"
    near_bed = c.find("chair", near="bed")
    chairs = c.candidates("chair")
    assert box_gap(near_bed.bbox, c.find("bed").bbox) == min(box_gap(o.bbox, c.find("bed").bbox) for o in chairs)
    origin = np.array([-2.3, -0.5])
    closest = c.find("chair", origin_xy=origin)
    assert closest.bbox[0, 0] < -2.0  # the west armchair
    with pytest.raises(SSOMotionError, match="has no 'grand piano'; it has"):
        c.find("grand piano")
    with pytest.raises(SSOMotionError, match="reference"):
        c.find("chair", near="piano")

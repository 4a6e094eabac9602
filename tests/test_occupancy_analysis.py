"""The occupancy readings in one place (``ssomotion.occupancy.analysis``): the floor height
under a two-layer floor with a table on it, and the connected components of a label, cropped
grid or not, with the neighbourhood they are asked for."""

import numpy as np
import pytest

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.analysis import floor_height, label_components
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL


def _occ(voxels: dict[tuple[int, int, int], str], size=(12, 12, 30)) -> SceneOccupancy:
    index = np.array(list(voxels), np.int32).reshape(-1, 3)
    label = np.array([GLOBAL.id_of(n) for n in voxels.values()], np.int32)
    return SceneOccupancy.from_voxels(index, np.zeros((len(index), 3), np.uint8), label, 0.04, np.array([-1.0, -2.0, -0.5]), size)


def test_the_floor_is_the_top_of_its_most_common_column():
    vox = {(i, j, k): "floor" for i in range(10) for j in range(10) for k in (2, 3)}  # a slab two voxels thick
    vox.update({(i, j, 20): "table" for i in range(3, 6) for j in range(3, 6)})  # a table top above it
    vox.update({(0, 0, 5): "floor"})  # one column's floor voxel higher up (a ramp's edge)
    occ = _occ(vox)
    assert floor_height(occ) == pytest.approx(-0.5 + 3.5 * 0.04)  # the centre of layer 3, the slab's top
    no_label = _occ({k: "table" for k, v in vox.items() if v == "floor"})  # no floor label: the lowest layers
    assert floor_height(no_label) == pytest.approx(-0.5 + 2.5 * 0.04)
    with pytest.raises(SSOMotionError, match="empty"):
        floor_height(_occ({}))


def test_components_of_a_label_with_faces_or_corners():
    vox = {(1, 1, 1): "chair", (1, 1, 2): "chair", (2, 2, 3): "chair",  # a corner-touching pair of pieces
           (8, 8, 8): "chair", (8, 9, 8): "chair", (9, 9, 8): "chair",  # a separate L of three
           (5, 5, 5): "table"}
    occ = _occ(vox)
    idx, ids, sizes = label_components(occ, GLOBAL.id_of("chair"))  # 26 neighbours: two objects
    assert sorted(sizes[1:].tolist()) == [3, 3] and sizes[0] == 0
    assert len({ids[i] for i, v in enumerate(map(tuple, idx)) if v[0] < 5}) == 1
    assert ids[[tuple(v) for v in idx].index((1, 1, 1))] == 1  # numbered in raster order
    _, ids6, sizes6 = label_components(occ, GLOBAL.id_of("chair"), connectivity=1)  # faces only: the pair splits
    assert sorted(sizes6[1:].tolist()) == [1, 2, 3]
    idx0, ids0, sizes0 = label_components(occ, GLOBAL.id_of("bed"))
    assert idx0.shape == (0, 3) and len(ids0) == 0 and sizes0.tolist() == [0]

"""The scene's furniture as a signed distance field, without its floor (*ours*).

:class:`~ssomotion.model.sdf.SceneSDF` makes every occupied voxel solid, the floor
included, so a sole standing on the floor (the floor height is the centre of its top voxel
layer, :func:`~ssomotion.synthesis.navigation.floor_height`) reads 2 cm "inside". The
interaction refinement (:mod:`ssomotion.synthesis.refine`) treats the floor as its own
half-space, so it needs the rest: the object solid of the penetration measure
(:func:`ssomotion.penetration.object_solid`: cavities filled with the floor in place, so a
sofa's shell closed by the floor becomes solid, then the floor-class voxels taken out) as a
differentiable :class:`~ssomotion.model.sdf.SceneSDF`. Cached per occupancy.
"""

from __future__ import annotations

import weakref

import numpy as np

from ssomotion.model.sdf import SceneSDF, signed_distance
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.penetration import object_solid

_CACHE: "weakref.WeakKeyDictionary[SceneOccupancy, SceneSDF]" = weakref.WeakKeyDictionary()


def furniture_sdf(occ: SceneOccupancy, pad: int = 8) -> SceneSDF:
    """SDF (metres, negative inside) of ``occ`` without the floor classes
    (:data:`ssomotion.semantics.groups.FLOOR_CLASSES`: ``floor``, ``floor_mat``, ``rug``,
    ``mat``); ``pad`` empty voxels on every side. The same object for the same ``occ``."""
    if occ in _CACHE:
        return _CACHE[occ]
    solid, origin = object_solid(occ, floor=None, pad=pad)
    if not solid.any():  # nothing but floor: everything is outside
        values = np.full(solid.shape, 1.0, np.float32)
    else:
        values = signed_distance(solid, occ.voxel_size)
    sdf = SceneSDF(values, origin, occ.voxel_size)
    _CACHE[occ] = sdf
    return sdf

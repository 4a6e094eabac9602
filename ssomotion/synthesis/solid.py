"""The scene's furniture as a signed distance field, without its floor (*ours*).

:class:`~ssomotion.model.sdf.SceneSDF` makes every occupied voxel solid, the floor
included, so a sole standing on the floor (the floor height is the centre of its top voxel
layer, :func:`~ssomotion.synthesis.navigation.floor_height`) reads 2 cm "inside". The
interaction refinement (:mod:`ssomotion.synthesis.refine`) treats the floor as its own
half-space, so it needs the rest: :func:`furniture_sdf` fills the cavities with the floor
in place (a sofa's shell closed by the floor becomes solid, as in ``SceneSDF``) and then
takes the floor-class voxels out before the distance transform. Cached per occupancy.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy import ndimage

from ssomotion.model.sdf import UNFILLED_CLASSES, SceneSDF, signed_distance
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.config import DEFAULT_NAVIGATION

_CACHE: "weakref.WeakKeyDictionary[SceneOccupancy, SceneSDF]" = weakref.WeakKeyDictionary()


def furniture_sdf(occ: SceneOccupancy, pad: int = 8) -> SceneSDF:
    """SDF (metres, negative inside) of ``occ`` without the floor classes of
    :class:`~ssomotion.synthesis.config.NavigationConfig` (``floor``, ``floor_mat``, ``rug``,
    ``mat``); ``pad`` empty voxels on every side. The same object for the same ``occ``."""
    if occ in _CACHE:
        return _CACHE[occ]
    labels, _ = occ.dense()
    labels = np.pad(labels, pad)
    solid = labels > 0
    solid |= ndimage.binary_fill_holes(solid & ~np.isin(labels, [GLOBAL.id_of(n) for n in UNFILLED_CLASSES]))
    floor_ids = [GLOBAL.index[n] for n in DEFAULT_NAVIGATION.floor_labels if n in GLOBAL.index]
    solid &= ~np.isin(labels, floor_ids)
    if not solid.any():  # nothing but floor: everything is outside
        values = np.full(labels.shape, 1.0, np.float32)
    else:
        values = signed_distance(solid, occ.voxel_size)
    sdf = SceneSDF(values, occ.min_bound + (0.5 - pad) * occ.voxel_size, occ.voxel_size)
    _CACHE[occ] = sdf
    return sdf

"""Scenes: the Scene type, loaders for PROX / PROX-E / Replica / any mesh, procedural rooms.

Names are imported lazily (PEP 562), so the procedural rooms and the Scene type load
without the file loaders.
"""

from __future__ import annotations

from ssomotion.lazy import lazy_exports

_EXPORTS = {
    "SCENE_FORMATS": "loaders", "detect_format": "loaders", "load_scene": "loaders", "save_scene": "loaders",
    "Scene": "scene", "SceneObject": "scene",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

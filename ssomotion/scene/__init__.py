"""Scenes: the Scene type, loaders for PROX / PROX-E / Replica / any mesh, procedural rooms."""

from ssomotion.scene.loaders import SCENE_FORMATS, detect_format, load_scene, save_scene
from ssomotion.scene.scene import Scene, SceneObject

__all__ = ["SCENE_FORMATS", "Scene", "SceneObject", "detect_format", "load_scene", "save_scene"]

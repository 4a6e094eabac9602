"""Scenes: the Scene type, loaders for PROX / PROX-E / Replica / any mesh, procedural rooms."""

from ssomotion.scene.scene import Scene, SceneObject

__all__ = ["Scene", "SceneObject"]

"""The session's display options: the layer switches (:data:`LAYER_DEFAULTS`), the scene
colours, the wall mode and the tri-plane map modes: :class:`DisplayOptions`, one part of
:class:`viewer.session.Session` (``session.display``; the session forwards its commands and
state).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

from ssomotion.occupancy.triplane import PLANES
from ssomotion.render.cutaway import WALL_MODES
from viewer.changes import Change
from viewer.maps import MAP_MODES

LAYER_DEFAULTS: Mapping[str, bool] = MappingProxyType({
    "scene": True,  # scene mesh
    "voxels": False,  # SSO voxels
    "sensor_box": True,  # the 4 x 4 x 3.2 m sensor grid box
    "sensor_points": False,  # every 10th sensor, occupied ones coloured
    "body": True,
    "skeleton": True,
    "penetration": True,  # body vertices inside the scene in red
    "markers": True,  # start, goal, task target
    "path": True,  # planned path
    "trajectory": True,  # the motion's pelvis track
    "legend": True,  # label legend (semantic colours)
})  # fmt: skip
SCENE_COLORS = ("rgb", "semantic")


class DisplayOptions:
    """What a :class:`~viewer.session.Session` shows and how (``session``: its owner, whose
    observers it notifies)."""

    def __init__(self, session):
        self.session = session
        self._layers = dict(LAYER_DEFAULTS)
        self.scene_colors = "rgb"
        self.walls = "cutaway"
        self.map_modes: dict[str, str] = {p: "rgb" for p in PLANES}

    @property
    def layers(self) -> Mapping[str, bool]:
        return MappingProxyType(self._layers)

    def set_layer(self, name: str, visible: bool) -> bool:
        if name not in self._layers:
            self.session.error(f"no layer {name!r}; layers: {', '.join(self._layers)}")
            return False
        if self._layers[name] != bool(visible):
            self._layers[name] = bool(visible)
            self.session.notify(Change.LAYERS)
        return True

    def toggle_layer(self, name: str) -> bool:
        return self.set_layer(name, not self._layers.get(name, False))

    def set_scene_colors(self, mode: str) -> bool:
        if mode not in SCENE_COLORS:
            self.session.error(f"scene colours must be one of {', '.join(SCENE_COLORS)}, got {mode!r}")
            return False
        self.scene_colors = mode
        self.session.notify(Change.DISPLAY)
        return True

    def set_walls(self, mode: str) -> bool:
        if mode not in WALL_MODES:
            self.session.error(f"walls must be one of {', '.join(WALL_MODES)}, got {mode!r}")
            return False
        self.walls = mode
        self.session.notify(Change.DISPLAY)
        return True

    def set_map_mode(self, plane: str, mode: str) -> bool:
        """Show ``plane`` (or ``all``) as ``rgb``, ``depth`` or ``semantic``."""
        if mode not in MAP_MODES or (plane != "all" and plane not in PLANES):
            self.session.error(f"map mode: plane must be one of {', '.join(PLANES)} or all and mode one of {', '.join(MAP_MODES)}")
            return False
        for p in PLANES if plane == "all" else (plane,):
            self.map_modes[p] = mode
        self.session.notify(Change.DISPLAY)
        return True

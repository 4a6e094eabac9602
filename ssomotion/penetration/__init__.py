"""The project's one penetration measure: depth into a scene's objects and under its floor
(:mod:`.measure`), the floor itself (:mod:`.floor`), and per-frame profiles of motions
(:mod:`.profile`). Used by the viewer, the whole-motion gates and the evaluation."""

from ssomotion.penetration.floor import NO_FLOOR_NOTE, Floor, find_floor
from ssomotion.penetration.measure import DEFAULT_PENETRATION, PenetrationConfig, PenetrationMeasure, object_solid
from ssomotion.penetration.profile import (
    CHANNEL_TITLES,
    CHANNELS,
    PenetrationChannel,
    PenetrationProfile,
    body_poser,
    motion_penetration,
    vertex_penetration,
)

__all__ = ["NO_FLOOR_NOTE", "Floor", "find_floor", "DEFAULT_PENETRATION", "PenetrationConfig", "PenetrationMeasure",
           "object_solid", "CHANNELS", "CHANNEL_TITLES", "PenetrationChannel", "PenetrationProfile", "body_poser", "motion_penetration",
           "vertex_penetration"]

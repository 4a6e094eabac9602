"""Synthesis planning: instructions -> sub-tasks -> walks and sit / lie target poses.

* :mod:`~ssomotion.synthesis.instructions`: rule-based parsing of text into :class:`Task`.
* :mod:`~ssomotion.synthesis.objects`: the objects an instruction can name.
* :mod:`~ssomotion.synthesis.navigation`: walkable maps from the SSO, A*, timed paths.
* :mod:`~ssomotion.synthesis.surfaces`: seat / lying surfaces (annotated or from the SSO).
* :mod:`~ssomotion.synthesis.targets`: sit / lie target poses and their approach poses.
* :mod:`~ssomotion.synthesis.plan`: :func:`plan_tasks`, what the rollout rolls out.
* :mod:`~ssomotion.synthesis.config`: the numbers (official and ours), once.

Names are imported lazily (PEP 562), so checking an instruction's wording
(:mod:`~ssomotion.synthesis.instructions`) loads neither torch nor the scene stack.
"""

from __future__ import annotations

from ssomotion.lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("DEFAULT_NAVIGATION", "DEFAULT_TARGET", "DEFAULT_TIMING", "NavigationConfig", "SurfaceConfig",
                     "TargetConfig", "TimingConfig"), "config"),
    **dict.fromkeys(("ObjectRef", "Task", "parse_instructions"), "instructions"),
    **dict.fromkeys(("Navigator", "Path", "WalkableMap", "floor_height"), "navigation"),
    **dict.fromkeys(("ObjectCatalog", "objects_from_occupancy"), "objects"),
    **dict.fromkeys(("PlanConfig", "PlannedTask", "Planner", "plan_instructions", "plan_tasks"), "plan"),
    **dict.fromkeys(("TargetPose", "standing_params", "target_pose"), "targets"),
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

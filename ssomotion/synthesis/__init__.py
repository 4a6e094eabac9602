"""Synthesis planning: instructions -> sub-tasks -> walks and sit / lie target poses.

* :mod:`~ssomotion.synthesis.instructions`: rule-based parsing of text into :class:`Task`.
* :mod:`~ssomotion.synthesis.objects`: the objects an instruction can name.
* :mod:`~ssomotion.synthesis.navigation`: walkable maps from the SSO, A*, timed paths.
* :mod:`~ssomotion.synthesis.surfaces`: seat / lying surfaces (annotated or from the SSO).
* :mod:`~ssomotion.synthesis.targets`: sit / lie target poses and their approach poses.
* :mod:`~ssomotion.synthesis.plan`: :func:`plan_tasks`, what the rollout rolls out.
* :mod:`~ssomotion.synthesis.config`: the numbers (official and ours), once.
"""

from ssomotion.synthesis.config import (
    DEFAULT_NAVIGATION,
    DEFAULT_TARGET,
    DEFAULT_TIMING,
    NavigationConfig,
    SurfaceConfig,
    TargetConfig,
    TimingConfig,
)
from ssomotion.synthesis.instructions import ObjectRef, Task, parse_instructions
from ssomotion.synthesis.navigation import Navigator, Path, WalkableMap, floor_height
from ssomotion.synthesis.objects import ObjectCatalog, objects_from_occupancy
from ssomotion.synthesis.plan import PlanConfig, PlannedTask, Planner, plan_instructions, plan_tasks
from ssomotion.synthesis.targets import TargetPose, standing_params, target_pose

__all__ = [
    "DEFAULT_NAVIGATION", "DEFAULT_TARGET", "DEFAULT_TIMING", "NavigationConfig", "SurfaceConfig", "TargetConfig",
    "TimingConfig", "ObjectRef", "Task", "parse_instructions", "Navigator", "Path", "WalkableMap", "floor_height",
    "ObjectCatalog", "objects_from_occupancy", "PlanConfig", "PlannedTask", "Planner", "plan_instructions",
    "plan_tasks", "TargetPose", "standing_params", "target_pose",
]

"""The benchmark tasks; importing this package registers them (see :mod:`envs.registry`)."""

from envs.tasks.base import Intent, StepInfo, Task, TaskConfig, TaskEnv
from envs.tasks.lasa_arm import LasaArm, LasaArmConfig
from envs.tasks.polish import Polish, PolishConfig
from envs.tasks.reach_obstacle import ReachObstacle, ReachObstacleConfig

__all__ = [
    "Intent",
    "LasaArm",
    "LasaArmConfig",
    "Polish",
    "PolishConfig",
    "ReachObstacle",
    "ReachObstacleConfig",
    "StepInfo",
    "Task",
    "TaskConfig",
    "TaskEnv",
]

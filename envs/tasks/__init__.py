"""The benchmark tasks: one module per task, the task interface and its environment.

:mod:`envs.tasks.registry` registers the built-in tasks (``envs.ALL``, ``envs.load``);
a new task is a module here with a :class:`Task` subclass and its config, added to the
registry's built-in list.
"""

from envs.tasks.base import Intent, StartBoxConfig, StepInfo, Task, TaskConfig
from envs.tasks.env import TaskEnv
from envs.tasks.lasa_arm_v1 import LasaArm, LasaArmConfig
from envs.tasks.lasa_arm_v2 import LasaArmV2, LasaArmV2Config
from envs.tasks.polish_v1 import Polish, PolishConfig
from envs.tasks.polish_v2 import PolishV2, PolishV2Config
from envs.tasks.reach_obstacle_v1 import ReachObstacle, ReachObstacleConfig

__all__ = [
    "Intent",
    "LasaArm",
    "LasaArmConfig",
    "LasaArmV2",
    "LasaArmV2Config",
    "Polish",
    "PolishConfig",
    "PolishV2",
    "PolishV2Config",
    "ReachObstacle",
    "ReachObstacleConfig",
    "StartBoxConfig",
    "StepInfo",
    "Task",
    "TaskConfig",
    "TaskEnv",
]

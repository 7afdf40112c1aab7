"""lmds: Locally Modulated Dynamical Systems and GP-MDS, a pure numpy/scipy library.

The reshaped system is ``xdot = M(x) f(x)`` with ``M = (1 + kappa) R(theta)``
learned from demonstrations by :class:`GPMDS`; see its docstring for the
guarantees (no spurious attractor, exact locality, identity at the attractor).
:mod:`lmds.learners` holds the learner interface, the registry of learners (GP-MDS
and the baselines, plus third-party ones) and the stability check.
"""

from lmds import lasa, learners, metrics, rotations
from lmds.dynamics import DynamicalSystem, LimitCycleDS, LinearDS, ds_from_dict
from lmds.exceptions import (
    InvalidInputError,
    LearnerLoadError,
    LMDSError,
    ModelFormatError,
    UnknownLearnerError,
    UnknownNameError,
    WorkerError,
)
from lmds.gpmds import GPMDS, ModulationParameters
from lmds.rollout import RolloutResult, RolloutStatus, rollout
from lmds.settings import GPMDSSettings

__version__ = "0.1.0"

__all__ = [
    "GPMDS",
    "DynamicalSystem",
    "GPMDSSettings",
    "InvalidInputError",
    "LMDSError",
    "LearnerLoadError",
    "LimitCycleDS",
    "LinearDS",
    "ModelFormatError",
    "ModulationParameters",
    "RolloutResult",
    "RolloutStatus",
    "UnknownLearnerError",
    "UnknownNameError",
    "WorkerError",
    "__version__",
    "ds_from_dict",
    "lasa",
    "learners",
    "metrics",
    "rollout",
    "rotations",
]

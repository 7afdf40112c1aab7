"""lmds: Locally Modulated Dynamical Systems and GP-MDS, a pure numpy/scipy library.

The reshaped system is ``xdot = M(x) f(x)`` with ``M = (1 + kappa) R(theta)``
learned from demonstrations by :class:`GPMDS`; see its docstring for the
guarantees (no spurious attractor, exact locality, identity at the attractor).
"""

from lmds import lasa, metrics, rotations
from lmds.dynamics import DynamicalSystem, LimitCycleDS, LinearDS, ds_from_dict
from lmds.exceptions import InvalidInputError, LMDSError, ModelFormatError, UnknownNameError
from lmds.gpmds import GPMDS, Hyperparameters, ModulationParameters
from lmds.rollout import RolloutResult, RolloutStatus, rollout

__version__ = "0.1.0"

__all__ = [
    "GPMDS",
    "DynamicalSystem",
    "Hyperparameters",
    "InvalidInputError",
    "LMDSError",
    "LimitCycleDS",
    "LinearDS",
    "ModelFormatError",
    "ModulationParameters",
    "RolloutResult",
    "RolloutStatus",
    "UnknownNameError",
    "__version__",
    "ds_from_dict",
    "lasa",
    "metrics",
    "rollout",
    "rotations",
]

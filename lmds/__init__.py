"""lmds: Locally Modulated Dynamical Systems and GP-MDS, a pure numpy/scipy library."""

from lmds.exceptions import InvalidInputError, LMDSError, ModelFormatError, UnknownNameError

__version__ = "0.1.0"

__all__ = [
    "InvalidInputError",
    "LMDSError",
    "ModelFormatError",
    "UnknownNameError",
    "__version__",
]

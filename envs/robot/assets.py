"""Where the MJCF models are: ``assets/`` in a checkout, ``envs/_assets`` in a wheel."""

from __future__ import annotations

from pathlib import Path

from envs.exceptions import NotFoundError

__all__ = ["assets_dir"]

_ENVS = Path(__file__).resolve().parents[1]  # the envs package


def assets_dir() -> Path:
    """The folder holding ``<arm>/<arm>.xml``, ``<arm>/scene.xml`` and the shared pieces.

    An installed wheel carries the models inside the package (``envs/_assets``, copied
    there by the build); a checkout or an editable install reads ``assets/`` at the top of
    the repository.

    Raises:
        NotFoundError: neither folder exists (a broken installation).
    """
    for candidate in (_ENVS / "_assets", _ENVS.parent / "assets"):
        if candidate.is_dir():
            return candidate
    raise NotFoundError(
        f"the MJCF models are missing: looked in {_ENVS / '_assets'} (installed wheel) and "
        f"{_ENVS.parent / 'assets'} (checkout); reinstall lmds-bench"
    )

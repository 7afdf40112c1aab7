"""Build hook: the wheel carries the MJCF models of ``assets/`` as ``envs/_assets``.

The models stay at the top of the repository (``assets/``); a checkout (and an editable
install) reads them there, an installed wheel from ``envs/_assets`` (see
:func:`envs.robot.assets.assets_dir`). Everything else is in ``pyproject.toml``.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ASSET_SUFFIXES = (".xml", ".md", ".stl", ".obj", ".png")


class BuildWithAssets(build_py):
    """``build_py`` that also copies ``assets/`` into the built ``envs`` package."""

    def run(self) -> None:
        super().run()
        src = Path(__file__).resolve().parent / "assets"
        dst = Path(self.build_lib) / "envs" / "_assets"
        for f in sorted(src.rglob("*")):
            if f.is_file() and f.suffix.lower() in ASSET_SUFFIXES:
                target = dst / f.relative_to(src)
                self.mkpath(str(target.parent))
                self.copy_file(str(f), str(target))


setup(cmdclass={"build_py": BuildWithAssets})

import subprocess
import sys

import lmds


def test_public_names_exist():
    for name in lmds.__all__:
        assert hasattr(lmds, name), name
    assert len(set(lmds.__all__)) == len(lmds.__all__)


def test_lmds_never_imports_the_simulation_stack():
    code = (
        "import pkgutil, importlib, sys, lmds\n"
        "for m in pkgutil.iter_modules(lmds.__path__):\n"
        "    importlib.import_module('lmds.' + m.name)\n"
        "bad = [m for m in ('mujoco', 'envs', 'rerun', 'dm_control', 'pinocchio', 'mink')"
        " if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)

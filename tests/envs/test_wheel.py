"""The wheel: pyproject.toml lists every package, the wheel carries the code, the lock and
the MJCF models, and a normal (non-editable) install runs a MuJoCo task from outside the
checkout."""

from __future__ import annotations

import fnmatch
import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _setuptools_config() -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"
    ]


def _files(folder: Path) -> list[Path]:
    return sorted(f for f in folder.rglob("*") if f.is_file() and "__pycache__" not in f.parts)


def test_pyproject_lists_every_package_and_model_folder():
    cfg = _setuptools_config()
    listed = cfg["packages"]
    assert len(listed) == len(set(listed)), "a package is listed twice"
    expected = {"envs._assets"}
    for top in ("lmds", "envs"):
        for f in _files(ROOT / top):
            expected.add(".".join(f.parent.relative_to(ROOT).parts))
    for f in _files(ROOT / "assets"):
        expected.add(".".join(("envs._assets", *f.parent.relative_to(ROOT / "assets").parts)))
    assert set(listed) == expected, "pyproject.toml [tool.setuptools] packages is out of date"
    assert cfg["package-dir"] == {"envs._assets": "assets"}
    patterns = [p.rsplit("/", 1)[-1] for p in cfg["package-data"]["envs._assets"]]
    for f in _files(ROOT / "assets"):
        assert any(fnmatch.fnmatch(f.name, p) for p in patterns), f"{f} would not ship"


def _build_wheel(out: Path) -> Path:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(ROOT)],
        check=True,
    )
    (wheel,) = out.glob("lmds_bench-*.whl")
    return wheel


@pytest.mark.slow
def test_wheel_carries_the_models(tmp_path):
    names = set(zipfile.ZipFile(_build_wheel(tmp_path)).namelist())
    for arm in ("wam", "kuka"):
        assert f"envs/_assets/{arm}/{arm}.xml" in names
        assert f"envs/_assets/{arm}/scene.xml" in names
    assert "envs/_lock/requirements.txt" in names
    for f in _files(ROOT / "assets"):
        assert f"envs/_assets/{f.relative_to(ROOT / 'assets').as_posix()}" in names
    for top in ("lmds", "envs"):
        for f in _files(ROOT / top):
            if f.suffix == ".py":
                assert f.relative_to(ROOT).as_posix() in names
    assert not any(n.startswith("assets/") for n in names)  # only inside the package


@pytest.mark.slow
def test_installed_wheel_runs_a_task_outside_the_checkout(tmp_path):
    wheel = _build_wheel(tmp_path / "dist")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    install = [str(py), "-m", "pip", "install", "-q"]
    lock = ROOT / "envs" / "_lock" / "requirements.txt"
    subprocess.run([*install, "-r", str(lock)], check=True)  # as the README's set-up does
    subprocess.run([*install, str(wheel)], check=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    out = work / "x.json"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    env.pop("PYTHONPATH", None)
    subprocess.run(
        [
            str(env_dir / "bin" / "lmds-bench"),
            "run",
            "reach-obstacle-v1",
            "--arm",
            "wam",
            "--seed",
            "1",
            "--episodes",
            "1",
            "--json",
            str(out),
        ],
        check=True,
        cwd=work,
        env=env,
    )
    doc = json.loads(out.read_text())
    assert doc["task"] == "reach-obstacle-v1" and doc["arm"] == "wam" and doc["seed"] == 1
    assert len(doc["episodes"]) >= 1
    # the installed package, not the checkout, was imported
    where = subprocess.run(
        [str(py), "-c", "import envs; print(envs.__file__)"],
        check=True,
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    ).stdout
    assert str(env_dir) in where and str(ROOT) not in where

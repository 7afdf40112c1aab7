"""The package layout: file sizes and the direction of imports between the layers.

Layers, bottom up: ``lmds`` (never imports envs or the simulators), ``envs.robot``,
``envs.tasks``, ``envs.teaching``, ``envs.outputs``, ``envs.sweep``, then the command line
(``envs.commands``, ``envs.cli``). A layer imports only from the layers below it (and
the shared ``envs.exceptions`` / ``envs.versions``). Imports are read with ``ast``,
including those inside functions and ``TYPE_CHECKING`` blocks.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MAX_LINES = 500
MAX_CLASS_LINES = 300

# Not yet split far enough: capped at today's size so they can only shrink.
_PENDING_FILES: dict[str, int] = {}
_PENDING_CLASSES = {"RerunHook": 326, "GPMDS": 308}

LAYERS = (
    "envs.robot",
    "envs.tasks",
    "envs.perturb",
    "envs.teaching",
    "envs.outputs",
    "envs.sweep",
    "envs.commands",
)
TOP = ("envs.cli",)


def _sources(*folders: str) -> list[Path]:
    return sorted(p for f in folders for p in (REPO / f).rglob("*.py"))


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _layer(module: str) -> int | None:
    for i, layer in enumerate((*LAYERS, *TOP)):
        if _within(module, layer):
            return i
    return None


def test_the_layout_is_as_documented():
    for package in LAYERS:
        assert (REPO / package.replace(".", "/") / "__init__.py").is_file(), package


@pytest.mark.parametrize("path", _sources("envs", "lmds"), ids=lambda p: str(p.relative_to(REPO)))
def test_no_source_file_is_over_500_lines(path):
    rel = str(path.relative_to(REPO))
    n = len(path.read_text().splitlines())
    assert n <= max(MAX_LINES, _PENDING_FILES.get(rel, 0)), (
        f"{rel} has {n} lines (at most {MAX_LINES}); split it by responsibility"
    )


@pytest.mark.parametrize("path", _sources("envs", "lmds"), ids=lambda p: str(p.relative_to(REPO)))
def test_no_class_is_over_300_lines(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            n = node.end_lineno - node.lineno + 1
            limit = max(MAX_CLASS_LINES, _PENDING_CLASSES.get(node.name, 0))
            assert n <= limit, f"{path.name}: class {node.name} has {n} lines"


@pytest.mark.parametrize("path", _sources("envs"), ids=lambda p: str(p.relative_to(REPO)))
def test_layers_import_only_from_below(path):
    me = _module_name(path)
    mine = _layer(me)
    if mine is None:  # envs/__init__, exceptions, _unknown_name, versions, provenance, gym
        return
    for name in _imports(path):
        other = _layer(name)
        if other is not None and not _within(name, (*LAYERS, *TOP)[mine]):
            assert other < mine, f"{me} imports {name}: a layer may only import layers below"


def test_tasks_never_import_the_registry():
    registry = "envs.tasks.registry"
    for path in _sources("envs/tasks"):
        if _module_name(path) in (registry, "envs.tasks"):
            continue
        bad = [n for n in _imports(path) if _within(n, registry)]
        assert not bad, f"{path.name} imports the registry (the registry imports the tasks)"
    assert "envs.tasks" not in {n for n in _imports(REPO / "envs/tasks/__init__.py")} - {
        "envs.tasks"
    }


def test_robot_layer_knows_nothing_of_tasks_teaching_or_outputs():
    for path in _sources("envs/robot"):
        for name in _imports(path):
            for above in ("envs.tasks", "envs.teaching", "envs.outputs", "envs.cli"):
                assert not _within(name, above), f"{path.name} imports {name}"


@pytest.mark.parametrize("path", _sources("lmds"), ids=lambda p: str(p.relative_to(REPO)))
def test_lmds_never_imports_envs_or_the_simulators(path):
    for name in _imports(path):
        root = name.split(".")[0]
        assert root not in ("envs", "mujoco", "dm_control", "mink", "pinocchio", "rerun"), (
            f"{path.name} imports {name}"
        )

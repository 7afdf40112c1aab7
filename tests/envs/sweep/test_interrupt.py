"""Slow: a sweep and the LASA benchmark stopped by signals, and a sweep resumed; local vs Ray.

The commands run as real processes in their own process group (as in a terminal, where
Ctrl-C reaches the whole group); every process of the group is checked gone afterwards.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.slow

FAST = [
    "--tasks",
    "reach-obstacle-v1",
    "--arms",
    "wam,kuka",
    "--teachers",
    "none",
    "--set",
    "eval_starts=[[0.5, 0.1, 0.26]]",
    "--set",
    "max_episodes=1",
    "--set",
    "time_limit=2",
]


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": "disable"}
    return subprocess.Popen(
        [sys.executable, "-m", "envs.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _group(pgid: int) -> list[int]:
    out = []
    for p in psutil.process_iter(["pid"]):
        try:
            if os.getpgid(p.pid) == pgid and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except (ProcessLookupError, psutil.NoSuchProcess):
            continue
    return out


def _all_gone(pids: list[int]) -> bool:
    def alive(pid: int) -> bool:
        try:
            return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    return not any(alive(p) for p in pids)


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def _records(folder: Path) -> dict[str, tuple[int, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in folder.glob("*.json")}


def _interrupt_after_first_record(tmp_path: Path, sig: int) -> tuple[Path, list[str], str]:
    store = tmp_path / "store"
    args = ["suite", *FAST, "--seeds", "0-4", "--out", str(store), "--workers", "2"]
    proc = _start(args, tmp_path)
    try:
        assert _wait_for(lambda: any(store.glob("*.json")), 300), "no run finished"
        children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        assert children, "the sweep has no worker processes"
        t0 = time.monotonic()
        os.killpg(proc.pid, sig)  # as a terminal's Ctrl-C: the whole group
        _, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert elapsed < 5.0, f"took {elapsed:.1f} s to stop"
    assert proc.returncode == 130, err
    assert _wait_for(lambda: not _group(proc.pid), 3), f"survivors: {_group(proc.pid)}"
    assert _all_gone(children)
    return store, args, err


def test_sigint_stops_a_sweep_keeps_finished_runs_and_the_rerun_computes_the_rest(tmp_path):
    store, args, err = _interrupt_after_first_record(tmp_path, signal.SIGINT)
    assert "interrupted by SIGINT" in err and "resume with: lmds-bench suite" in err
    kept = _records(store)
    assert 1 <= len(kept) < 10
    assert not [p for p in store.iterdir() if p.suffix != ".json"], "temporary files left"
    for _, data in kept.values():
        doc = json.loads(data)
        assert doc["run_status"] == "ok" and doc["converged"] is False
    # the rerun computes only what is missing and leaves the stored files untouched
    proc = _start([*args, "--json", str(tmp_path / "suite.json")], tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert f"10 run(s): {len(kept)} stored, {10 - len(kept)} to compute" in err
    after = _records(store)
    assert len(after) == 10
    assert {k: after[k] for k in kept} == kept
    # the summary from the store equals that of an uninterrupted sweep's store
    doc = json.loads((tmp_path / "suite.json").read_text())
    assert doc["runs"] == 10 and doc["failed"] == 0
    assert [r["runs"] for r in doc["summary"]] == [5, 5]
    assert "10 run(s) in the store, 0 failed" in out


def test_sigterm_stops_a_sweep_too(tmp_path):
    _, _, err = _interrupt_after_first_record(tmp_path, signal.SIGTERM)
    assert "interrupted by SIGTERM" in err


def test_a_killed_driver_leaves_no_worker_behind(tmp_path):
    store = tmp_path / "store"
    proc = _start(["suite", *FAST, "--seeds", "0-4", "--out", str(store)], tmp_path)
    try:
        assert _wait_for(lambda: len(psutil.Process(proc.pid).children()) >= 2, 120)
        children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        time.sleep(2)  # the workers are busy
        proc.kill()  # SIGKILL to the driver alone
        proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _wait_for(lambda: _all_gone(children), 5), "a worker outlived the killed driver"


def test_sigint_stops_the_lasa_benchmark_with_no_json_and_no_partial_plot(tmp_path):
    plots, doc = tmp_path / "plots", tmp_path / "lasa.json"
    args = ["lasa", "--workers", "2", "--json", str(doc), "--plots", str(plots)]
    proc = _start(args, tmp_path)
    try:
        assert _wait_for(lambda: plots.is_dir() and any(plots.glob("*.png")), 300)
        time.sleep(0.5)
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert elapsed < 5.0, f"took {elapsed:.1f} s to stop"
    assert proc.returncode == 130 and "interrupted" in err
    assert _wait_for(lambda: not _group(proc.pid), 3), f"survivors: {_group(proc.pid)}"
    assert not doc.exists()
    assert not [p.name for p in plots.iterdir() if p.suffix != ".png"], "temporary plot left"
    for png in plots.glob("*.png"):
        assert png.read_bytes()[:4] == b"\x89PNG"


def _strip(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in ("timings",)}


def test_local_and_ray_give_the_same_results(tmp_path):
    pytest.importorskip("ray")
    spec = tmp_path / "small.toml"
    spec.write_text(
        'name = "small"\ntasks = ["reach-obstacle-v1"]\narms = ["wam", "kuka"]\n'
        'teachers = ["perfect", "none"]\nseeds = "0"\n'
        "[overrides]\nmax_episodes = 1\ntime_limit = 3\neval_starts = [[0.5, 0.1, 0.26]]\n"
    )
    stores = {}
    for backend in ("local", "ray"):
        stores[backend] = tmp_path / backend
        proc = _start(
            ["sweep", str(spec), "--backend", backend, "--out", str(stores[backend])], tmp_path
        )
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
        assert f"on {backend} (2 worker(s))" in out
    local, ray_ = (sorted(stores[b].glob("*.json")) for b in ("local", "ray"))
    assert [p.name for p in local] == [p.name for p in ray_] and len(local) == 4
    for a, b in zip(local, ray_, strict=True):
        assert _strip(json.loads(a.read_text())) == _strip(json.loads(b.read_text()))

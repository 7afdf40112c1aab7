"""Real ``lmds-bench sweep`` drivers on one store: two at once compute each run once, a
driver killed with SIGKILL leaves its runs to the other, a full or read-only store
mid-sweep ends with one line and the command that resumes (real tmpfs mounts), an
unreachable Ray address fails fast. The slow ones run real (cheap) runs of
reach-obstacle-v1."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sweep_mounts import remount, tmpfs

from envs.cli import main

SPEC = """
name = "eight"
tasks = ["reach-obstacle-v1"]
arms = ["wam"]
teachers = ["none"]
seeds = "0-7"
[overrides]
max_episodes = 1
time_limit = {time_limit}
eval_starts = [[0.5, 0.1, 0.26]]
"""
RUN_LINE = re.compile(r"^\s+\[\d+/\d+\]\s+[\d.]+ s\s+reach-obstacle-v1 wam none seed (\d+)\s", re.M)
OTHER_HOST = "lmds-other-host"


def _spec(tmp_path: Path, time_limit: float = 0.5) -> Path:
    path = tmp_path / "eight.toml"
    path.write_text(SPEC.format(time_limit=time_limit))
    return path


def _start(args: list[str], cwd: Path, prefix: tuple[str, ...] = ()) -> subprocess.Popen:
    return subprocess.Popen(
        [*prefix, sys.executable, "-m", "envs.cli", *args],
        cwd=cwd,
        env={**os.environ, "MUJOCO_GL": "disable"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def _computed(err: str) -> list[int]:
    """The seeds a driver computed and recorded (its per-run progress lines)."""
    return [int(s) for s in RUN_LINE.findall(err)]


def _records(store: Path) -> dict[int, dict]:
    docs = [json.loads(p.read_text()) for p in store.glob("*.json")]
    return {d["seed"]: d for d in docs}


def _leftovers(store: Path) -> list[str]:
    return sorted(p.name for p in store.iterdir() if p.suffix != ".json")


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _claims(store: Path) -> dict[str, dict]:
    out = {}
    for p in store.glob("*.claim"):
        with contextlib.suppress(OSError, ValueError):
            out[p.name] = json.loads(p.read_text())
    return out


@pytest.mark.slow
def test_two_drivers_started_together_compute_the_8_runs_once_between_them(tmp_path):
    spec, store = _spec(tmp_path, time_limit=1.0), tmp_path / "store"
    args = ["sweep", str(spec), "--out", str(store), "--workers", "2"]
    procs = [_start(args, tmp_path), _start(args, tmp_path)]
    try:
        results = [p.communicate(timeout=600) for p in procs]
    finally:
        _stop(*procs)
    seeds = []
    for proc, (out, err) in zip(procs, results, strict=True):
        assert proc.returncode == 0, err
        assert "8 run(s) in the store, 0 failed" in out
        done = _computed(err)
        assert done, f"a driver computed nothing:\n{err}"
        m = re.search(r"this time (\d+) computed, (\d+) skipped(?:, (\d+) by other)?", out)
        assert m and int(m[1]) == len(done)
        assert int(m[1]) + int(m[2]) + int(m[3] or 0) == 8, out
        seeds += done
    assert sorted(seeds) == list(range(8))  # 8 runs computed, not 16
    assert sorted(_records(store)) == list(range(8))
    assert _leftovers(store) == []


@pytest.fixture
def other_host():
    """A prefix that runs a command as if on another machine (its own host name, in a new
    UTS namespace); skips where that is not permitted."""
    prefix = ("unshare", "--uts", "sh", "-c", 'hostname "$0" && exec "$@"', OTHER_HOST)
    try:
        res = subprocess.run([*prefix, "hostname"], capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        pytest.skip("unshare is not installed")
    if res.returncode != 0 or res.stdout.strip() != OTHER_HOST:
        pytest.skip(f"cannot give a process another host name here: {res.stderr.strip()}")
    return prefix


@pytest.mark.slow
@pytest.mark.parametrize("where", ["another machine", "this machine"])
def test_a_driver_killed_by_sigkill_leaves_its_claimed_runs_to_the_other(tmp_path, where, request):
    prefix = request.getfixturevalue("other_host") if where == "another machine" else ()
    stale = 3.0 if where == "another machine" else 60.0
    spec, store = _spec(tmp_path, time_limit=2.0), tmp_path / "store"
    args = ["sweep", str(spec), "--out", str(store), "--workers", "2", "--stale-claim", str(stale)]
    victim = _start(args, tmp_path, prefix)
    survivor = _start(args, tmp_path)
    try:

        def both_hold_claims() -> bool:
            pids = {c.get("pid") for c in _claims(store).values()}
            return victim.pid in pids and survivor.pid in pids

        assert _wait_for(both_hold_claims, 120), "the drivers never held claims together"
        victim.kill()  # SIGKILL, the driver alone: its workers die with it
        _, victim_err = victim.communicate(timeout=30)
        left = {n: c for n, c in _claims(store).items() if c["pid"] == victim.pid}
        assert left, "the killed driver held no claim"
        host = OTHER_HOST if prefix else socket.gethostname()
        assert {c["host"] for c in left.values()} == {host}
        out, err = survivor.communicate(timeout=600)
    finally:
        _stop(victim, survivor)
    assert survivor.returncode == 0, err
    assert "8 run(s) in the store, 0 failed" in out
    by_victim, by_survivor = _computed(victim_err), _computed(err)
    assert sorted(by_victim + by_survivor) == list(range(8))  # each run once, all done
    records = {p.name: p for p in store.glob("*.json")}
    assert len(records) == 8 and _leftovers(store) == []
    for name, claim in left.items():  # the killed driver's runs, computed by the survivor
        record = records[name.removesuffix(".claim") + ".json"]
        assert json.loads(record.read_text())["seed"] in by_survivor
        waited = record.stat().st_mtime - claim["heartbeat"]
        if prefix:  # another machine's claim: taken over once stale
            assert waited >= stale
        else:  # a dead driver on this machine: at once, long before the 60 s
            assert waited < stale


def _resume(err: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run the command the error line says resumes (``lmds-bench`` as this venv's)."""
    line = err.strip().splitlines()[-1]
    command = shlex.split(line.split("resume with: ", 1)[1])
    assert command[0] == "lmds-bench"
    return subprocess.run(
        [sys.executable, "-m", "envs.cli", *command[1:]],
        cwd=cwd,
        env={**os.environ, "MUJOCO_GL": "disable"},
        capture_output=True,
        text=True,
        timeout=600,
    )


def _one_error_line(err: str, store: Path) -> str:
    assert "Traceback" not in err, err
    line = err.strip().splitlines()[-1]
    assert line.startswith("lmds-bench sweep: error: cannot "), err
    assert f"stored in {store}" in line and "resume with: lmds-bench sweep " in line
    return line


@pytest.mark.slow
def test_a_full_disk_mid_sweep_ends_with_one_line_and_the_command_that_resumes(tmp_path):
    spec = _spec(tmp_path)
    with tmpfs(tmp_path / "store", "size=12k") as store:  # two claims, then no room
        proc = subprocess.run(
            [sys.executable, "-m", "envs.cli", "sweep", str(spec), "--out", str(store)],
            cwd=tmp_path,
            env={**os.environ, "MUJOCO_GL": "disable"},
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert proc.returncode == 1, proc.stderr
        line = _one_error_line(proc.stderr, store)
        assert "No space left on device (ENOSPC)" in line and f"{store}/" in line
        assert os.listdir(store) == []  # no record half-written, no claim left
        remount(store, "size=2m")
        again = _resume(proc.stderr, tmp_path)
        assert again.returncode == 0, again.stderr
        assert "8 run(s) in the store, 0 failed" in again.stdout
        assert sorted(_records(store)) == list(range(8)) and _leftovers(store) == []


@pytest.mark.slow
def test_a_store_turned_read_only_mid_sweep_ends_with_one_line_and_resumes_at_once(tmp_path):
    spec = _spec(tmp_path, time_limit=2.0)
    with tmpfs(tmp_path / "store", "size=2m") as store:
        proc = _start(["sweep", str(spec), "--out", str(store)], tmp_path)
        try:
            recorded = lambda: list(store.glob("*.json")) and list(store.glob("*.claim"))  # noqa: E731
            assert _wait_for(recorded, 300), "no run was recorded"
            remount(store, "ro")
            _, err = proc.communicate(timeout=300)
        finally:
            _stop(proc)
        assert proc.returncode == 1, err
        line = _one_error_line(err, store)
        assert "Read-only file system (EROFS)" in line
        stored = len(list(store.glob("*.json")))
        assert f"{stored} of 8 run(s) stored" in line
        assert not list(store.glob(".*"))  # no temporary file
        remount(store, "rw")
        # the claims the driver could not remove are a dead driver's on this machine:
        # the resumed sweep takes them at once, as a single driver resumes today
        again = _resume(err, tmp_path)
        assert again.returncode == 0, again.stderr
        assert "waiting for" not in again.stderr
        assert f"8 run(s): {stored} stored, {8 - stored} to compute" in again.stderr
        assert sorted(_records(store)) == list(range(8)) and _leftovers(store) == []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_ray_address_that_does_not_answer_fails_at_once_with_one_line(tmp_path):
    pytest.importorskip("ray")
    port = _free_port()
    args = ["sweep", str(_spec(tmp_path)), "--out", str(tmp_path / "store")]
    args += ["--backend", "ray", "--address", f"127.0.0.1:{port}"]
    # without the probe, ray.init retries such an address for many minutes
    proc = subprocess.run(
        [sys.executable, "-m", "envs.cli", *args],
        cwd=tmp_path,
        env={**os.environ, "MUJOCO_GL": "disable", "RAY_AUTH_MODE": "disabled"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"lmds-bench sweep: error: Ray at 127.0.0.1:{port} does not answer")
    assert "Connection refused" in lines[0]
    assert not (tmp_path / "store").exists() or not os.listdir(tmp_path / "store")


@pytest.mark.parametrize("value", ["0", "0.5", "-3", "nan"])
def test_a_bad_stale_claim_time_is_refused_before_anything_runs(tmp_path, capsys, value):
    args = ["sweep", str(_spec(tmp_path)), "--out", str(tmp_path / "store")]
    with pytest.raises(SystemExit) as info:
        main([*args, "--stale-claim", value])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"lmds-bench sweep: error: --stale-claim must be a number of seconds >= 1, "
        f"got {float(value)}"
    )
    assert not (tmp_path / "store").exists()


@pytest.mark.parametrize("command", ["sweep", "suite"])
def test_the_help_of_sweep_and_suite_tells_about_shared_stores(capsys, command):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--stale-claim SECONDS" in text and "default 60" in text
    assert "Several drivers" in text and "store could not be written mid-sweep" in text

"""Claims of runs by drivers sharing a store: exclusive, refreshed, released, taken over
when stale; several drivers of trivial jobs share one store; a full or read-only store
mid-sweep (real tmpfs mounts). Claims are real files; other drivers are real processes
where it matters (a dead pid, racing takers)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from sweep_mounts import remount, tmpfs

from envs.exceptions import ConfigError, StoreError
from envs.sweep.backends import LocalBackend
from envs.sweep.claims import CLAIM_BYTES, Claims, check_stale_s, os_reason
from envs.sweep.job import trivial
from envs.sweep.runner import run_sweep
from envs.sweep.spec import Job
from envs.sweep.store import Store, run_key

JOB = Job("reach-obstacle-v1", "wam", "none", 0, {"sleep_s": 0.2}, {"max_episodes": 1})
REPO = Path(__file__).resolve().parents[3]


def _jobs(n: int, sleep_s: float = 0.2) -> list[Job]:
    return [dataclasses.replace(JOB, seed=s, overrides={"sleep_s": sleep_s}) for s in range(n)]


def _stem(store: Store, job: Job) -> str:
    return store.path(job, run_key(job)).stem


def _plant(path: Path, *, host: str, pid: int, age_s: float, machine: str = "elsewhere") -> float:
    """A claim as another driver on another machine would have written it, its last
    heartbeat ``age_s`` ago; returns that heartbeat [unix s]."""
    beat = time.time() - age_s
    doc = {"driver": "f" * 32, "host": host, "pid": pid, "machine": machine}
    doc |= {"started": beat, "heartbeat": beat}
    path.write_text(json.dumps(doc).ljust(CLAIM_BYTES - 1) + "\n")
    os.utime(path, (beat, beat))
    return beat


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.suffix != ".json")


def test_a_claim_is_exclusive_says_who_holds_it_and_is_released(tmp_path):
    a, b = Claims(tmp_path), Claims(tmp_path)
    assert a.acquire("run-1")
    path = tmp_path / "run-1.claim"
    doc = json.loads(path.read_text())
    assert doc["driver"] == a.token and doc["pid"] == os.getpid() and doc["host"] == a.host
    assert doc["heartbeat"] == pytest.approx(time.time(), abs=5)
    assert path.stat().st_size == CLAIM_BYTES
    assert not b.acquire("run-1")
    holder = b.holder("run-1")
    assert holder is not None and holder.describe() == f"{a.host} pid {os.getpid()}"
    assert holder.age_s < 5
    b.release("run-1")  # not b's: stays
    assert path.exists()
    a.release("run-1")
    assert not path.exists() and b.holder("run-1") is None
    assert b.acquire("run-1") and json.loads(path.read_text())["driver"] == b.token
    b.close()
    assert _leftovers(tmp_path) == []


def test_the_heartbeat_refreshes_held_claims_in_place(tmp_path):
    with Claims(tmp_path, stale_s=1.0) as a:
        assert a.heartbeat_s == 0.25
        assert a.acquire("r")
        first = json.loads((tmp_path / "r.claim").read_text())
        time.sleep(1.5)  # past the stale time: only the heartbeats keep it live
        again = json.loads((tmp_path / "r.claim").read_text())
        assert again["heartbeat"] > first["heartbeat"] and again["started"] == first["started"]
        assert Claims(tmp_path, stale_s=1.0).holder("r") is not None
        assert not Claims(tmp_path, stale_s=1.0).acquire("r")
    assert not (tmp_path / "r.claim").exists()  # leaving releases


def test_a_stale_claim_is_taken_over_and_its_old_owner_lets_go(tmp_path):
    old = Claims(tmp_path, stale_s=1.0)  # never started: no heartbeat, as if hung
    assert old.acquire("r")
    taker = Claims(tmp_path, stale_s=1.0)
    assert not taker.acquire("r")
    time.sleep(1.3)
    assert taker.holder("r") is None  # stale
    assert taker.acquire("r")
    assert json.loads((tmp_path / "r.claim").read_text())["driver"] == taker.token
    old.beat()  # the old owner notices and stops refreshing it
    assert old.held() == []
    old.release("r")  # and does not remove the new owner's claim
    assert (tmp_path / "r.claim").exists()
    assert _leftovers(tmp_path) == ["r.claim"]


def test_a_claim_of_a_dead_driver_on_this_machine_is_taken_at_once(tmp_path):
    code = (
        "import os, sys; from envs.sweep.claims import Claims; "
        "c = Claims(sys.argv[1]); assert c.acquire('r'); os._exit(0)"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, cwd=REPO)
    dead = json.loads((tmp_path / "r.claim").read_text())
    assert dead["pid"] != os.getpid()
    assert Claims(tmp_path).acquire("r")  # the default 60 s stale time has not passed
    # a fresh claim of a pid that does not exist here, from another machine, is respected
    _plant(tmp_path / "s.claim", host="far", pid=dead["pid"], age_s=0.0)
    c = Claims(tmp_path)
    assert not c.acquire("s") and c.holder("s").describe() == f"far pid {dead['pid']}"


TAKER = """
import sys, time
from envs.sweep.claims import Claims
root, at = sys.argv[1], float(sys.argv[2])
c = Claims(root, stale_s=5.0)
time.sleep(max(0.0, at - time.time()))
print(int(c.acquire("r")), c.token, flush=True)
"""


def test_of_many_drivers_taking_over_one_stale_claim_one_wins(tmp_path):
    for _ in range(3):
        _plant(tmp_path / "r.claim", host="far", pid=1, age_s=100.0)
        at = time.time() + 1.5  # all start together, after their imports
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", TAKER, str(tmp_path), str(at)],
                cwd=REPO,
                stdout=subprocess.PIPE,
                text=True,
            )
            for _ in range(6)
        ]
        results = [p.communicate(timeout=60)[0].split() for p in procs]
        winners = [token for won, token in results if won == "1"]
        assert len(winners) == 1, results
        assert json.loads((tmp_path / "r.claim").read_text())["driver"] == winners[0]
        assert _leftovers(tmp_path) == ["r.claim"]  # no moved-away claim left behind
        (tmp_path / "r.claim").unlink()


def test_a_late_taker_that_moved_a_fresh_claim_puts_it_back(tmp_path):
    path = tmp_path / "r.claim"
    _plant(path, host="far", pid=1, age_s=100.0)
    judged = path.read_bytes()  # both takers read the stale claim ...
    first, late = Claims(tmp_path, stale_s=5.0), Claims(tmp_path, stale_s=5.0)
    assert first.acquire("r")  # ... the first takes it over ...
    inode = path.stat().st_ino
    assert not late._take_over(path, judged)  # ... the late one moves the new claim: back
    assert json.loads(path.read_text())["driver"] == first.token
    assert path.stat().st_ino == inode and _leftovers(tmp_path) == ["r.claim"]
    first.beat()
    assert first.held() == [path]


def test_the_stale_claim_time_is_checked():
    assert check_stale_s(3) == 3.0
    for bad in (0, 0.5, -1, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="--stale-claim must be a number of seconds >= 1"):
            check_stale_s(bad)


def _two_drivers(store: Store, jobs: list[Job], **kw) -> list:
    outs: list = [None, None]

    def drive(k: int) -> None:
        outs[k] = run_sweep(jobs, store, LocalBackend(1), fn=trivial, progress=False, **kw)

    threads = [threading.Thread(target=drive, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    return outs


def test_two_drivers_on_one_store_compute_each_run_once(tmp_path):
    store = Store(tmp_path)
    jobs = _jobs(8, sleep_s=0.3)
    a, b = _two_drivers(store, jobs)
    assert a.done + b.done == 8 and a.failed + b.failed == 0
    assert a.done >= 1 and b.done >= 1  # both did work
    for out in (a, b):
        assert out.remaining == 0 and out.skipped + out.done + out.others == 8
    assert len(store.records(jobs, a.keys)) == 8
    assert _leftovers(tmp_path) == []
    # run again: everything is stored, nothing claimed
    again = run_sweep(jobs, store, LocalBackend(1), fn=trivial, progress=False)
    assert (again.skipped, again.done) == (8, 0)


def test_a_driver_waits_for_a_live_claim_and_takes_it_over_when_stale(tmp_path):
    store = Store(tmp_path)
    jobs = _jobs(3, sleep_s=0.0)
    claim = tmp_path / f"{_stem(store, jobs[0])}.claim"
    alive, waiting = threading.Event(), threading.Event()
    alive.set()
    beats = [_plant(claim, host="far", pid=4242, age_s=0.0)]

    def other_driver() -> None:  # refreshes its claim until it "dies" (stops beating)
        while alive.is_set():
            time.sleep(0.2)
            beats.append(_plant(claim, host="far", pid=4242, age_s=0.0))

    def announce(line: str) -> None:
        lines.append(line)
        if line.startswith("waiting for"):
            alive.clear()
            waiting.set()

    lines: list[str] = []
    beating = threading.Thread(target=other_driver)
    beating.start()
    try:
        kw = {"fn": trivial, "progress": False, "stale_claim_s": 2.0, "announce": announce}
        out = run_sweep(jobs, store, LocalBackend(1), **kw)
    finally:
        alive.clear()
        beating.join()
    assert waiting.is_set(), lines
    assert (out.done, out.others, out.remaining) == (3, 0, 0)
    assert (
        "waiting for 1 run(s) claimed by another driver (far pid 4242); a claim not "
        "refreshed for 2 s is taken over"
    ) in lines
    record = store.path(jobs[0], run_key(jobs[0]))
    assert store.read(record)["seed"] == 0 and _leftovers(tmp_path) == []
    assert record.stat().st_mtime - beats[-1] >= 2.0  # taken over only once stale


@pytest.mark.parametrize("redo", [False, True])
def test_a_run_another_driver_records_meanwhile_is_not_computed_again(tmp_path, redo):
    store = Store(tmp_path)
    jobs = _jobs(3, sleep_s=0.0)
    keys = [run_key(j) for j in jobs]
    if redo:  # old records: --redo computes them again, except the one the other redoes
        for job, key in zip(jobs, keys, strict=True):
            store.write(job, key, "ok", {"seed": job.seed, "old": True}, 0.0)
        past = time.time() - 100
        for job, key in zip(jobs, keys, strict=True):
            os.utime(store.path(job, key), (past, past))
    claim = tmp_path / f"{_stem(store, jobs[1])}.claim"
    _plant(claim, host="far", pid=4242, age_s=0.0)
    waiting = threading.Event()

    def announce(line: str) -> None:
        if line.startswith("waiting for 1 run(s)"):
            waiting.set()

    result: list = []

    def drive() -> None:
        backend = LocalBackend(1)
        kw = {"fn": trivial, "progress": False, "redo": redo, "announce": announce}
        result.append(run_sweep(jobs, store, backend, **kw))

    t = threading.Thread(target=drive)
    t.start()
    try:
        assert waiting.wait(60), "the driver did not wait for the claimed run"
        # the other driver records its run and releases its claim
        store.write(jobs[1], keys[1], "ok", {"seed": 1, "by": "far"}, 0.0)
        claim.unlink()
    finally:
        t.join(timeout=60)
    out = result[0]
    assert (out.done, out.others, out.remaining) == (2, 1, 0)
    assert store.read(store.path(jobs[1], keys[1]))["by"] == "far"
    if redo:
        assert not any("old" in r for r in store.records(jobs, keys))


def _records_the_next_run_too(job: dict) -> dict:
    """A job that, while it runs, records the next seed as another driver would (in the
    worker process, between this driver's plan and its claim of that run)."""
    nxt = Job(**{**job, "seed": job["seed"] + 1})
    Store(job["overrides"]["store"]).write(nxt, run_key(nxt), "ok", {"seed": nxt.seed}, 0.0)
    return {"seed": job["seed"]}


def test_the_store_is_checked_again_right_after_a_claim(tmp_path):
    store = Store(tmp_path)
    jobs = [dataclasses.replace(JOB, seed=s, overrides={"store": str(tmp_path)}) for s in (0, 1)]
    out = run_sweep(jobs, store, LocalBackend(1), fn=_records_the_next_run_too, progress=False)
    assert (out.skipped, out.done, out.others) == (0, 1, 1)  # seed 1 was not computed again
    assert store.read(store.path(jobs[1], out.keys[1]))["run_status"] == "ok"
    assert _leftovers(tmp_path) == []


def test_a_full_disk_mid_sweep_is_a_store_error_and_leaves_nothing_half_written(tmp_path):
    with tmpfs(tmp_path / "full", "size=12k") as folder:  # 3 pages of 4 KiB
        store = Store(folder)
        jobs = _jobs(6, sleep_s=0.0)
        with pytest.raises(StoreError, match=r"No space left on device \(ENOSPC\)") as info:
            run_sweep(jobs, store, LocalBackend(1), fn=trivial, progress=False)
        assert str(folder) in str(info.value) and "claim file" not in str(info.value)
        stored = store.records(jobs, [run_key(j) for j in jobs])
        assert 1 <= len(stored) < 6  # it failed mid-sweep
        assert _leftovers(folder) == []  # no temporary file, no claim
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            store.path(j, run_key(j)).name for j in jobs[: len(stored)]
        )
        remount(folder, "size=1m")
        again = run_sweep(jobs, store, LocalBackend(1), fn=trivial, progress=False)
        assert (again.skipped, again.done) == (len(stored), 6 - len(stored))


def test_a_read_only_store_is_refused_before_any_run(tmp_path):
    with tmpfs(tmp_path / "ro", "ro,size=1m") as folder:
        with pytest.raises(ConfigError, match="is not writable: Read-only file system"):
            run_sweep(_jobs(2), Store(folder), LocalBackend(1), fn=trivial, progress=False)


def test_a_store_turned_read_only_mid_sweep_is_a_store_error(tmp_path):
    with tmpfs(tmp_path / "rw", "size=1m") as folder:
        store = Store(folder)
        jobs = _jobs(6, sleep_s=0.5)
        errors: list[BaseException] = []

        def drive() -> None:
            try:
                run_sweep(jobs, store, LocalBackend(1), fn=trivial, progress=False)
            except BaseException as exc:
                errors.append(exc)

        t = threading.Thread(target=drive)
        t.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # one run recorded, the next one claimed
            if list(folder.glob("*.json")) and list(folder.glob("*.claim")):
                break
            time.sleep(0.02)
        remount(folder, "ro")
        t.join(timeout=60)
        assert len(errors) == 1 and isinstance(errors[0], StoreError), errors
        message = str(errors[0])
        assert "Read-only file system (EROFS)" in message
        assert "1 claim file(s) could not be removed" in message  # the run in flight
        assert not list(folder.glob("*.tmp")) and not list(folder.glob(".*"))
        remount(folder, "rw")
        # the claim left behind is this process's (alive): taken over once stale
        again = run_sweep(
            jobs, store, LocalBackend(1), fn=trivial, progress=False, stale_claim_s=1.0
        )
        assert again.skipped + again.done == 6 and _leftovers(folder) == []


def test_os_reason_names_the_error():
    assert os_reason(OSError(28, "No space left on device")) == ("No space left on device (ENOSPC)")
    assert os_reason(OSError("plain")) == "plain"

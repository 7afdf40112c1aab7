"""One exit-status convention for every subcommand; outputs checked before any compute."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from envs.cli import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, build_parser, main
from envs.exceptions import EnvsError

BIN = [sys.executable, "-m", "envs.cli"]
ENV = {**os.environ, "MUJOCO_GL": "disable"}


def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*BIN, *argv], capture_output=True, text=True, env=ENV, timeout=timeout)


def _one_line_error(proc: subprocess.CompletedProcess, command: str, needle: str) -> None:
    err = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr
    assert err, proc
    assert err[-1].startswith(f"lmds-bench {command}: error: ") or "usage:" in proc.stderr
    assert needle in proc.stderr


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "reach-obstacle-v1", "--seed", "-1"], "--seed"),
        (["run", "reach-obstacle-v1", "--episodes", "0"], "--episodes"),
        (["lasa", "--shapes", "NoShape"], "unknown shape 'NoShape'"),
        (["lasa", "--shapes", ""], "names no shape"),
        (["lasa", "--shapes", " , "], "names no shape"),
        (["lasa", "--workers", "0"], "--workers"),
        (["lasa", "--set", "gpmds.lengthscale=-1"], "lengthscale"),
    ],
)
def test_bad_usage_exits_2_with_one_line(argv, needle):
    proc = _cli(*argv)
    assert proc.returncode == EXIT_USAGE, proc.stderr
    _one_line_error(proc, argv[0], needle)
    assert proc.stdout == ""


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "reach-obstacle-v1", "--json", "/proc/x/out.json"],
        ["run", "reach-obstacle-v1", "--rerun", "/proc/x/run.rrd"],
        ["lasa", "--shapes", "Sshape", "--json", "/proc/x/out.json"],
        ["lasa", "--shapes", "Sshape", "--plots", "/proc/x/plots"],
        ["lasa", "--shapes", "Sshape", "--rerun", "/proc/x/lasa.rrd"],
    ],
)
def test_unwritable_outputs_fail_before_any_compute(argv):
    t0 = time.perf_counter()
    proc = _cli(*argv)
    wall = time.perf_counter() - t0
    assert proc.returncode == EXIT_USAGE, proc.stderr
    _one_line_error(proc, argv[0], "cannot write in /proc")
    assert "episode" not in proc.stderr and proc.stdout == ""
    print(f"{' '.join(argv[:1])}: refused in {wall:.2f} s")  # the issue asks for < 5 s


def test_output_path_kinds_are_checked(tmp_path):
    folder = tmp_path / "a-folder"
    folder.mkdir()
    afile = tmp_path / "a-file"
    afile.write_text("x")
    proc = _cli("run", "reach-obstacle-v1", "--json", str(folder))
    assert proc.returncode == EXIT_USAGE and "is a folder" in proc.stderr
    proc = _cli("lasa", "--shapes", "Sshape", "--plots", str(afile))
    assert proc.returncode == EXIT_USAGE and "is a file" in proc.stderr
    results = tmp_path / "results"
    results.mkdir()
    proc = _cli("report", str(results), "--out", str(afile / "report"))
    assert proc.returncode == EXIT_USAGE and "not a folder" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "a-folder", "results"]


def test_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = False
    if os.geteuid() == 0:  # root writes through chmod: use a read-only mount
        mounted = (
            subprocess.run(["mount", "-t", "tmpfs", "-o", "ro", "tmpfs", str(ro)]).returncode == 0
        )
        if not mounted:
            pytest.skip("running as root without the right to mount a read-only tmpfs")
    else:
        ro.chmod(0o555)
    try:
        proc = _cli("run", "reach-obstacle-v1", "--json", str(ro / "sub" / "out.json"))
        assert proc.returncode == EXIT_USAGE, proc.stderr
        _one_line_error(proc, "run", "cannot write in")
        proc = _cli("report", str(tmp_path), "--out", str(ro / "report"))
        assert proc.returncode == EXIT_USAGE, proc.stderr
    finally:
        if mounted:
            subprocess.run(["umount", str(ro)], check=True)
        else:
            ro.chmod(0o755)


def test_a_run_that_fails_while_computing_exits_1(monkeypatch, capsys):
    def boom(args):
        raise EnvsError("could not bring the end effector to [0.5, 0.0, 0.3]")

    parser = build_parser()
    monkeypatch.setattr("envs.cli.build_parser", lambda: parser)
    for action in parser._subparsers._group_actions[0].choices.values():
        action.set_defaults(func=boom)
    with pytest.raises(SystemExit) as exc:
        main(["list"])
    assert exc.value.code == EXIT_FAILED
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "lmds-bench list: run failed: could not bring the end effector to [0.5, 0.0, 0.3]"
    ]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_exits_130_and_leaves_no_file(tmp_path, sig):
    out = tmp_path / "out.json"
    rrd = tmp_path / "run.rrd"
    proc = subprocess.Popen(
        [*BIN, "run", "polish-v1", "--json", str(out), "--rerun", str(rrd)],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        env=ENV,
    )
    assert proc.stderr is not None
    line = proc.stderr.readline()  # the first line is printed once the task is built
    assert "polish-v1" in line
    time.sleep(1.0)
    t0 = time.perf_counter()
    proc.send_signal(sig)
    rest = proc.stderr.read()
    rc = proc.wait(timeout=30)
    stopped = time.perf_counter() - t0
    assert rc == EXIT_INTERRUPTED, rest
    assert "Traceback" not in rest
    name = "SIGTERM" if sig == signal.SIGTERM else "SIGINT"
    assert rest.strip().splitlines()[-1] == f"lmds-bench run: interrupted by {name}"
    assert stopped < 5.0
    assert list(Path(tmp_path).iterdir()) == []


def test_output_into_a_closed_pipe_ends_quietly():
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first line, as after `| head -0`
    try:
        proc = subprocess.run(
            [*BIN, "list", "--keys"], stdout=w, stderr=subprocess.PIPE, env=ENV, timeout=60
        )
    finally:
        os.close(w)
    err = proc.stderr.decode()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err

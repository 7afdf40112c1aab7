"""Render the default views of each kind of rerun recording to PNG, headless.

Records ``reach-obstacle-v1``, ``polish-v1`` and ``lasa-arm-v1`` (``lmds-bench run TASK
--rerun``, default arm, seed 0, perfect teacher) and the LASA benchmark (``lmds-bench
lasa --shapes ... --rerun``), opens each file in rerun's own viewer running headless
(``rerun.Viewer.spawn(headless=True)``, drawn by Mesa's software Vulkan driver when there is
no GPU) and saves screenshots of the whole viewer window, i.e. of the default blueprint
stored in the file: at the start, the middle and the end of the ``sim_time`` timeline
(one shot for the LASA recording, which has no timeline).

The viewer listens on 127.0.0.1 only; it runs with a throw-away ``HOME`` whose rerun
analytics config says disabled (rerun's documented switch, ``rerun analytics disable``),
and its update check and notification toasts are turned off. Nothing is persisted.

System packages (Debian/Ubuntu): ``bash scripts/setup_render.sh`` (``mesa-vulkan-drivers``).

    .venv/bin/python scripts/render_recordings.py --out renders
    .venv/bin/python scripts/render_recordings.py --out renders --reuse   # keep the .rrd files

Writes ``OUT/recordings/<kind>.rrd`` and ``OUT/<kind>_<start|middle|end>.png``; prints one
line per PNG. Exit code 0 when every screenshot was written, 1 otherwise, 2 when the viewer
cannot start (no Vulkan adapter: run the set-up script).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

TASKS = ("reach-obstacle-v1", "polish-v1", "lasa-arm-v1")
LASA_SHAPES = "CShape,Angle,Sine,WShape"
MOMENTS = {"start": 0.0, "middle": 0.5, "end": 1.0}


class ViewerUnavailable(RuntimeError):
    """The headless viewer could not start (typically: no Vulkan adapter)."""


def record(out: Path, tasks: list[str], shapes: str, reuse: bool) -> list[Path]:
    """Write one recording per task and one of the LASA benchmark into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cli = [sys.executable, "-m", "envs.cli"]
    jobs = [(out / f"{t}.rrd", [*cli, "run", t]) for t in tasks]
    if shapes:
        lasa = [*cli, "lasa", "--shapes", shapes, "--workers", "1"]
        jobs.append((out / "lasa.rrd", lasa))
    env = {**os.environ, "MUJOCO_GL": "disable"}
    paths = []
    for path, cmd in jobs:
        if not (reuse and path.exists()):
            t0 = time.perf_counter()
            done = subprocess.run(
                [*cmd, "--rerun", str(path)], capture_output=True, text=True, env=env
            )
            if done.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
            print(f"recorded {path} ({time.perf_counter() - t0:.0f} s)", flush=True)
        paths.append(path)
    return paths


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _private_home() -> tuple[Path, dict[str, str]]:
    """A throw-away HOME with rerun's analytics switched off before the viewer starts."""
    home = Path(tempfile.mkdtemp(prefix="rerun-render-"))
    env = {
        "HOME": str(home),
        "XDG_CONFIG_HOME": str(home / "config"),
        "XDG_DATA_HOME": str(home / "data"),
        "XDG_CACHE_HOME": str(home / "cache"),
        "XDG_RUNTIME_DIR": str(home / "run"),
    }
    (home / "run").mkdir(mode=0o700)
    cfg = home / "config" / "rerun" / "analytics.json"
    cfg.parent.mkdir(parents=True)
    cfg.write_text(
        json.dumps(
            {
                "analytics_enabled": False,
                "analytics_id": uuid.uuid4().hex,
                "metadata": {},
                "config_file_path": str(cfg),
                "data_dir_path": str(home / "data" / "rerun" / "analytics"),
            }
        )
    )
    return home, env


def _rerun_exe() -> str:
    exe = Path(sys.executable).parent / "rerun"
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def render(recordings: list[Path], out: Path, size: str = "1600x1000") -> list[Path]:
    """Open each recording in a headless viewer and save the screenshots; returns the PNGs."""
    import rerun as rr

    if not hasattr(rr, "Viewer"):
        raise ViewerUnavailable(
            f"rerun-sdk {rr.__version__} has no rerun.Viewer (the headless viewer needs "
            "rerun-sdk >= 0.46): pip install 'rerun-sdk>=0.46,<1'"
        )
    home, env = _private_home()
    saved = dict(os.environ)
    os.environ.update(env)
    port = _free_port()
    try:
        try:
            viewer = rr.Viewer.spawn(
                headless=True,
                port=port,
                hide_welcome_screen=True,
                executable_path=_rerun_exe(),
                extra_args=["--bind", "127.0.0.1", "--window-size", size],
            )
            viewer.set_settings(
                {"check_for_updates_on_startup": False, "show_notification_toasts": False}
            )
        except Exception as exc:  # the spawn raises on a missing adapter or binary
            raise ViewerUnavailable(f"the headless rerun viewer did not start: {exc}") from exc
        pngs: list[Path] = []
        try:
            for path in recordings:
                pngs.extend(_shots(viewer, path, out))
        finally:
            viewer.quit()
        return pngs
    finally:
        os.environ.clear()
        os.environ.update(saved)
        shutil.rmtree(home, ignore_errors=True)


def _shots(viewer, path: Path, out: Path) -> list[Path]:
    opened = viewer.open(str(path.resolve()))
    store = opened.store_ids[0] if opened.store_ids else None
    state = viewer.get_state()
    active = next(
        (r for r in state.recordings if r.store_id == (store or state.active_recording)), None
    )
    timeline = None
    if active is not None:
        timeline = next((t for t in active.timelines if t.name == "sim_time"), None)
    pngs = []
    moments = MOMENTS if timeline is not None else {"view": None}
    for label, frac in moments.items():
        if timeline is not None:
            span = timeline.end - timeline.start
            t_ns = int(timeline.start + frac * span)
            viewer.set_time("sim_time", duration=t_ns * 1e-9, play_state="paused")
        time.sleep(1.0)  # let the viewer load what the new time needs
        viewer.take_screenshot()  # one frame to settle the layout and the camera
        png = out / f"{path.stem}_{label}.png"
        png.write_bytes(viewer.take_screenshot())
        pngs.append(png)
        print(f"wrote {png}", flush=True)
    viewer.close(store_ids=[store] if store else None)
    return pngs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("renders"), help="folder of the PNGs")
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated task names")
    ap.add_argument("--lasa-shapes", default=LASA_SHAPES, help="LASA shapes ('' for none)")
    ap.add_argument("--reuse", action="store_true", help="keep recordings already written")
    ap.add_argument("--size", default="1600x1000", help="viewer window size (logical points)")
    args = ap.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    recordings = record(args.out / "recordings", tasks, args.lasa_shapes, args.reuse)
    try:
        pngs = render(recordings, args.out, args.size)
    except ViewerUnavailable as exc:
        hint = "" if "rerun.Viewer" in str(exc) else "\nInstall the system packages: "
        print(f"{exc}{hint and hint + 'bash scripts/setup_render.sh'}", file=sys.stderr)
        return 2
    expected = sum(3 if p.stem != "lasa" else 1 for p in recordings)
    return 0 if len(pngs) == expected and all(p.stat().st_size > 0 for p in pngs) else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""Render the default views of every kind of rerun recording to PNG, headless.

Records every task of the registry (``envs.tasks.registry.all_names()``: the v1 and v2
tasks) on each arm it runs on (``lmds-bench run TASK --arm ARM --seed SEED --rerun``,
perfect teacher; seed 700 by default, the polish-v2 case of issue 22) and the LASA
benchmark (``lmds-bench lasa --shapes ... --rerun``), opens each file in rerun's own viewer
running headless (``rerun.Viewer.spawn(headless=True)``, drawn by Mesa's software Vulkan
driver when there is no GPU) and saves screenshots of the whole viewer window, i.e. of
the default blueprint stored in the file: at the start, the middle and the end of the
``sim_time`` timeline (one shot for the LASA recording, which has no timeline).

The viewer listens on 127.0.0.1 only; it runs with a throw-away ``HOME`` whose rerun
analytics config says disabled (rerun's documented switch, ``rerun analytics disable``),
and its update check and notification toasts are turned off. Nothing is persisted.

System packages (Debian/Ubuntu): ``bash scripts/setup_render.sh`` (``mesa-vulkan-drivers``).

    .venv/bin/python scripts/render_recordings.py --out renders
    .venv/bin/python scripts/render_recordings.py --out renders --reuse   # keep the .rrd files
    # the screenshots of docs/rerun.md: the middle of each run, 1200 px wide
    .venv/bin/python scripts/render_recordings.py --out docs/rerun-screenshots \
        --recordings renders/recordings --moments middle --width 1200

Writes ``RECORDINGS/<task>_<arm>.rrd`` (default ``OUT/recordings``) and
``OUT/<task>_<arm>_<start|middle|end>.png``, ``OUT/lasa_view.png`` (atomically); prints one
line per PNG. Exit code 0 when every screenshot was written, 1 otherwise, 2 when the viewer
cannot start (no Vulkan adapter: run the set-up script).
"""

from __future__ import annotations

import argparse
import io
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

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from envs.tasks import registry  # noqa: E402

TASKS = registry.all_names()
LASA_SHAPES = "CShape,Angle,Sine,WShape"
MOMENTS = {"start": 0.0, "middle": 0.5, "end": 1.0}
SEED = 700
"""The seed of every task run (polish-v2 on the KUKA arm, seed 700: the case of issue 22)."""


class ViewerUnavailable(RuntimeError):
    """The headless viewer could not start (typically: no Vulkan adapter)."""


def arms_of(task: str) -> list[str]:
    """The arms ``task`` runs on, its default arm first."""
    cls = registry.get(task)
    return [cls.default_arm] + [a for a in cls.arms if a != cls.default_arm]


def jobs(
    tasks: list[str], arms: str = "all", seed: int = SEED, settings: list[str] = ()
) -> list[tuple[str, list[str]]]:
    """(recording stem, ``lmds-bench`` arguments) of each task run: every arm of each task
    (``arms="all"``), its default arm (``"default"``) or the listed ones (comma-separated,
    those the task runs on); ``settings`` (``KEY=VALUE``) go to every run as ``--set``."""
    wanted = None if arms in ("all", "default") else [a for a in arms.split(",") if a]
    out = []
    for task in tasks:
        runs = arms_of(task)
        runs = runs[:1] if arms == "default" else [a for a in runs if wanted is None or a in wanted]
        for arm in runs:
            extra = [x for kv in settings for x in ("--set", kv)]
            out.append((f"{task}_{arm}", ["run", task, "--arm", arm, "--seed", str(seed), *extra]))
    return out


def record(out: Path, runs: list[tuple[str, list[str]]], shapes: str, reuse: bool) -> list[Path]:
    """Write one recording per run and one of the LASA benchmark into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cli = [sys.executable, "-m", "envs.cli"]
    todo = [(out / f"{stem}.rrd", [*cli, *args]) for stem, args in runs]
    if shapes:
        lasa = [*cli, "lasa", "--shapes", shapes, "--workers", "1"]
        todo.append((out / "lasa.rrd", lasa))
    env = {**os.environ, "MUJOCO_GL": "disable"}
    paths = []
    for path, cmd in todo:
        if not (reuse and path.exists()):
            t0 = time.perf_counter()
            done = subprocess.run(
                [*cmd, "--rerun", str(path)], capture_output=True, text=True, env=env, cwd=REPO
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


def _write_png(path: Path, png: bytes, width: int | None) -> None:
    """Write ``png`` to ``path`` atomically; with ``width``, downscaled to that many pixels
    (if wider) and reduced to a 256-colour palette, so a page of them stays small (about
    100 KB each at 1200 px instead of 400)."""
    if width:
        from PIL import Image

        img = Image.open(io.BytesIO(png)).convert("RGB")
        if img.width > width:
            height = round(img.height * width / img.width)
            img = img.resize((width, height), Image.Resampling.LANCZOS)
        img = img.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
        buf = io.BytesIO()
        img.save(buf, format="PNG", optimize=True)
        png = buf.getvalue()
    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        tmp.write_bytes(png)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def render(
    recordings: list[Path],
    out: Path,
    size: str = "1600x1000",
    moments: dict[str, float] | None = None,
    width: int | None = None,
) -> list[Path]:
    """Open each recording in a headless viewer and save the screenshots at ``moments``
    (name: fraction of ``sim_time``, default :data:`MOMENTS`), downscaled to ``width``
    pixels if given; returns the PNGs. A recording whose shots fail is reported and
    tried once more in a fresh viewer."""
    import rerun as rr

    if not hasattr(rr, "Viewer"):
        raise ViewerUnavailable(
            f"rerun-sdk {rr.__version__} has no rerun.Viewer (the headless viewer needs "
            "rerun-sdk >= 0.46): pip install 'rerun-sdk>=0.46,<1'"
        )
    out.mkdir(parents=True, exist_ok=True)
    pngs: list[Path] = []
    failed = _render_in_viewer(rr, list(recordings), out, size, moments or MOMENTS, width, pngs)
    if failed:
        print(f"retrying {len(failed)} recording(s) in a fresh viewer", flush=True)
        _render_in_viewer(rr, failed, out, size, moments or MOMENTS, width, pngs)
    return pngs


def _render_in_viewer(rr, recordings, out, size, moments, width, pngs) -> list[Path]:
    """Shots of ``recordings`` in one viewer (appended to ``pngs``); returns the failed ones."""
    home, env = _private_home()
    saved = dict(os.environ)
    os.environ.update(env)
    port = _free_port()
    failed: list[Path] = []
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
        try:
            for path in recordings:
                try:
                    pngs.extend(_shots(viewer, path, out, moments, width))
                except Exception as exc:  # a viewer that stopped answering: try again later
                    print(f"failed {path}: {type(exc).__name__}: {exc}", flush=True)
                    failed.append(path)
        finally:
            try:
                viewer.quit()
            except Exception as exc:
                print(f"the viewer did not quit cleanly: {exc}", flush=True)
        return failed
    finally:
        os.environ.clear()
        os.environ.update(saved)
        shutil.rmtree(home, ignore_errors=True)


def _shots(viewer, path: Path, out: Path, moments: dict[str, float], width: int | None):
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
    todo = moments if timeline is not None else {"view": None}
    for label, frac in todo.items():
        if timeline is not None:
            span = timeline.end - timeline.start
            t_ns = int(timeline.start + frac * span)
            viewer.set_time("sim_time", duration=t_ns * 1e-9, play_state="paused")
        time.sleep(1.0)  # let the viewer load what the new time needs
        viewer.take_screenshot()  # one frame to settle the layout and the camera
        png = out / f"{path.stem}_{label}.png"
        _write_png(png, viewer.take_screenshot(), width)
        pngs.append(png)
        print(f"wrote {png}", flush=True)
    viewer.close(store_ids=[store] if store else None)
    return pngs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("renders"), help="folder of the PNGs")
    ap.add_argument(
        "--recordings", type=Path, default=None, help="folder of the .rrd files (OUT/recordings)"
    )
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated task names")
    ap.add_argument(
        "--arms", default="all", help="all (every arm of each task), default, or a list"
    )
    ap.add_argument("--seed", type=int, default=SEED, help=f"seed of every run (default {SEED})")
    ap.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="passed to every run"
    )
    ap.add_argument("--lasa-shapes", default=LASA_SHAPES, help="LASA shapes ('' for none)")
    ap.add_argument("--reuse", action="store_true", help="keep recordings already written")
    ap.add_argument("--size", default="1600x1000", help="viewer window size (logical points)")
    ap.add_argument(
        "--moments", default=",".join(MOMENTS), help="shots: start, middle, end (comma-separated)"
    )
    ap.add_argument("--width", type=int, default=None, help="downscale the PNGs to this width")
    args = ap.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    unknown = [t for t in tasks if t not in TASKS]
    moments = {m: MOMENTS[m] for m in args.moments.split(",") if m in MOMENTS}
    if unknown or not moments:
        print(f"unknown task(s) {unknown} or no moment in {args.moments!r}", file=sys.stderr)
        return 2
    runs = jobs(tasks, args.arms, args.seed, args.set)
    folder = args.recordings or args.out / "recordings"
    recordings = record(folder, runs, args.lasa_shapes, args.reuse)
    try:
        pngs = render(recordings, args.out, args.size, moments, args.width)
    except ViewerUnavailable as exc:
        hint = "" if "rerun.Viewer" in str(exc) else "\nInstall the system packages: "
        print(f"{exc}{hint and hint + 'bash scripts/setup_render.sh'}", file=sys.stderr)
        return 2
    expected = sum(len(moments) if p.stem != "lasa" else 1 for p in recordings)
    return 0 if len(pngs) == expected and all(p.stat().st_size > 0 for p in pngs) else 1


if __name__ == "__main__":
    raise SystemExit(main())

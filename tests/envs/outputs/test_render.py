"""The rendering check (scripts/render_recordings.py): each kind of recording opened in
rerun's headless viewer, screenshots of the default views written as PNG."""

from __future__ import annotations

import glob
import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("rerun")

_SCRIPT = Path(__file__).resolve().parents[3] / "scripts" / "render_recordings.py"


def _script():
    spec = importlib.util.spec_from_file_location("render_recordings", _SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["render_recordings"] = mod
    spec.loader.exec_module(mod)
    return mod


def _vulkan_icd() -> bool:
    dirs = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
    return any(glob.glob(f"{d}/*.json") for d in dirs)


@pytest.mark.slow
def test_every_kind_of_recording_renders(tmp_path):
    if not _vulkan_icd():
        pytest.skip(
            "no Vulkan driver (ICD) installed: the headless viewer needs Mesa's software "
            "Vulkan, see scripts/setup_render.sh"
        )
    mod = _script()
    assert set(mod.TASKS) >= {"polish-v2", "reach-obstacle-v2", "lasa-arm-v2"}  # v1 and v2
    assert {stem for stem, _ in mod.jobs(["polish-v2"])} == {"polish-v2_kuka", "polish-v2_wam"}
    tasks = "polish-v2,reach-obstacle-v1"
    args = ["--out", str(tmp_path), "--tasks", tasks, "--arms", "default"]
    rc = mod.main([*args, "--set", "max_episodes=1", "--lasa-shapes", "CShape,Angle"])
    if rc == 2:
        pytest.skip("the headless rerun viewer did not start on this machine")
    assert rc == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    for task in tasks.split(","):
        arm = mod.arms_of(task)[0]
        for moment in mod.MOMENTS:
            assert f"{task}_{arm}_{moment}.png" in names
    assert "lasa_view.png" in names
    import matplotlib.image

    for png in tmp_path.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = matplotlib.image.imread(png)[..., :3]
        assert img.shape[1] >= 1000, png.name
        # the left half holds the 3-D (or 2-D) views: drawn, not one flat colour
        left = img[100:-100, : img.shape[1] // 2]
        assert left.std() > 0.05, png.name
        assert len({tuple(px) for px in (left[::20, ::20] * 255).astype(int).reshape(-1, 3)}) > 50

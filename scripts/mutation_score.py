"""Print the mutation score of each target from mutmut's results in mutants/.

Usage: python scripts/mutation_score.py [TARGET ...] (the names of scripts/mutation.sh).
Killed: a test failed or timed out; survived: every covering test passed; no tests: no
fast test reaches the function. The score is killed / (killed + survived + no tests).
"""

from __future__ import annotations

import fnmatch
import json
import sys
import time
from pathlib import Path

GLOBS = {
    "gpmds": ["lmds.gpmds.*"],
    "rollout": ["lmds.rollout.*"],
    "metrics": ["lmds.metrics.*"],
    "rotations": ["lmds.rotations.*"],
    "reach_tracker": ["envs.tasks.reach_obstacle_v1.xǁReachTrackerǁ*"],
    "polish_tracker": ["envs.tasks.polish_v1.xǁPolishTrackerǁ*", "envs.tasks.polish_v1.x__wrap*"],
    "lasa_tracker": ["envs.tasks.lasa_arm_v1.xǁLasaTrackerǁ*"],
    "episode_rules": [
        "envs.tasks.env.x_arm_obstacle_contact*",
        "envs.tasks.env.x_slow_time*",
        "envs.tasks.env.x_may_stall*",
        "envs.tasks.env.x_episode_end*",
    ],
    "teacher": ["envs.teaching.teacher.*"],
}
SURVIVED = {0}  # mutmut's exit codes: 0 every test passed
NO_TESTS = {5, 33}  # no test reaches the function
# None: not run yet; anything else is a kill (1 a test failed, 3 pytest error, 24/36/152/255
# timeouts, -9/-11 crashes)


def main(targets: list[str]) -> int:
    results: dict[str, int | None] = {}
    for meta in Path("mutants").rglob("*.meta"):
        for _ in range(20):  # mutmut rewrites the file while it runs
            try:
                results.update(json.loads(meta.read_text())["exit_code_by_key"])
                break
            except json.JSONDecodeError:
                time.sleep(0.1)
    print(
        f"{'target':16} {'mutants':>7} {'killed':>6} {'survived':>8} {'no tests':>8} "
        f"{'unrun':>5} {'score':>6}"
    )
    for name in targets or list(GLOBS):
        keys = [k for k in results if any(fnmatch.fnmatchcase(k, g) for g in GLOBS[name])]
        codes = [results[k] for k in keys]
        killed = sum(c is not None and c not in SURVIVED | NO_TESTS for c in codes)
        survived = sum(c in SURVIVED for c in codes)
        untested = sum(c in NO_TESTS for c in codes)
        unrun = sum(c is None for c in codes)
        done = killed + survived + untested
        score = f"{100.0 * killed / done:5.1f}%" if done else "   -"
        print(f"{name:16} {len(keys):7} {killed:6} {survived:8} {untested:8} {unrun:5} {score:>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

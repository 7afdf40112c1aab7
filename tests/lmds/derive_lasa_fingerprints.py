#!/usr/bin/env python3
"""Regenerate ``lasa_fingerprints.json`` (beside this file) from the lasa-rollouts-v4 plans.

The plan files (one JSON per motion, published with the protocol) are the oracle; this
script derives compact constants from them (seeds, data fingerprints, motion extents and
a digest of each 48-start set) and checks that the project's own generator,
:func:`lmds.lasa.protocol_starts`, reproduces every plan before writing anything. The
constants file holds only hashes and a few scalars, never LASA data or plan positions,
so the default test run needs neither the plans nor a copy of the data.

Usage:
    python tests/lmds/derive_lasa_fingerprints.py            # check, then write
    python tests/lmds/derive_lasa_fingerprints.py --check    # compare with the file
    python tests/lmds/derive_lasa_fingerprints.py --plans DIR --out FILE
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from lmds import lasa  # noqa: E402
from lmds._io import atomic_write_bytes  # noqa: E402

# The plan files are not distributed with the repository: only CI places them beside the
# checkout (this default); elsewhere pass --plans, or the script stops with "not found".
DEFAULT_PLANS = REPO.parent / "shared" / "lasa-rollouts-v4"
DEFAULT_OUT = Path(__file__).resolve().with_name("lasa_fingerprints.json")
POSITION_TOL = 1e-12


def plan_constants(plan: dict) -> dict:
    """The constants of one plan file, computed from the plan alone."""
    starts = plan["starts"]
    return {
        "seed": int(plan["seed"]),
        "anchor_seed": lasa.protocol_seed(plan["motion"], plan["anchor_source"]),
        "data_fingerprint": plan["data_fingerprint"],
        "motion_extent": float(plan["motion_extent"]),
        "starts_sha256": lasa.starts_digest(
            np.array([s["position"] for s in starts], dtype=np.float64),
            [s["id"] for s in starts],
            [s["group"] for s in starts],
            [s["reference_demo"] for s in starts],
            [s.get("sample_index", -1) for s in starts],
        ),
    }


def check_generator(plan: dict, constants: dict) -> list[str]:
    """Compare the project's generator with one plan; return the problems found."""
    name = plan["motion"]
    problems: list[str] = []
    motion = lasa.load(name)
    gen = lasa.protocol_starts(name)
    starts = plan["starts"]
    if plan["version"] != lasa.PROTOCOL:
        problems.append(f"plan version {plan['version']!r} is not {lasa.PROTOCOL!r}")
    if motion.data_fingerprint != plan["data_fingerprint"]:
        problems.append("data fingerprint differs")
    if gen.seed != plan["seed"]:
        problems.append(f"seed {gen.seed} != plan {plan['seed']}")
    if abs(gen.motion_extent - plan["motion_extent"]) > POSITION_TOL:
        problems.append("motion extent differs")
    for key, ours in [
        ("id", list(gen.ids)),
        ("group", list(gen.groups)),
        ("reference_demo", [int(r) for r in gen.reference_demo]),
        ("sample_index", [int(s) for s in gen.sample_index]),
    ]:
        theirs = [s.get(key, -1) for s in starts]
        if ours != theirs:
            problems.append(f"{key} differs")
    err = np.max(np.abs(np.array([s["position"] for s in starts]) - gen.positions))
    if not err <= POSITION_TOL:
        problems.append(f"positions differ by up to {err:.3g}")
    if gen.digest != constants["starts_sha256"]:
        problems.append("starts digest differs (rounding boundary?)")
    return problems


def derive(plans_dir: Path) -> dict:
    """Read all plan files, check the generator against them, and build the constants."""
    files = sorted(plans_dir.glob("*.json"))
    plans = {}
    for path in files:
        plan = json.loads(path.read_text())
        plans[plan["motion"]] = plan
    if tuple(sorted(plans)) != lasa.NAMES:
        raise SystemExit(
            f"plan motions {sorted(plans)} in {plans_dir} are not lmds.lasa.NAMES {lasa.NAMES}"
        )
    motions = {}
    failures = []
    for name in lasa.NAMES:
        constants = plan_constants(plans[name])
        problems = check_generator(plans[name], constants)
        failures += [f"{name}: {p}" for p in problems]
        motions[name] = constants
    if failures:
        raise SystemExit("the generator does not reproduce the plans:\n" + "\n".join(failures))
    return {
        "protocol": lasa.PROTOCOL,
        "description": (
            "Derived from the lasa-rollouts-v4 plan files by "
            "tests/lmds/derive_lasa_fingerprints.py; hashes only, no LASA data. "
            "starts_sha256 = lmds.lasa.starts_digest(positions, ids, groups, "
            "reference_demo, sample_index) with positions rounded to 10 decimals; "
            "anchor_seed = lmds.lasa.protocol_seed(motion, 'lasa-rollouts-v2')."
        ),
        "motions": motions,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=Path, default=DEFAULT_PLANS, help="plan folder")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="constants file")
    parser.add_argument(
        "--check", action="store_true", help="do not write; fail if the file differs"
    )
    args = parser.parse_args(argv)
    if not args.plans.is_dir():
        print(f"plan folder not found: {args.plans}", file=sys.stderr)
        return 2
    text = json.dumps(derive(args.plans), indent=2) + "\n"
    if args.check:
        current = args.out.read_text() if args.out.is_file() else ""
        if current != text:
            print(f"{args.out} is out of date; rerun without --check", file=sys.stderr)
            return 1
        print(f"{args.out} matches the {len(lasa.NAMES)} plan files")
        return 0
    atomic_write_bytes(args.out, text.encode())
    print(f"checked {len(lasa.NAMES)} plan files against lmds.lasa; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Learner speed benchmark: learning and query time per learner, side by side; asserts nothing.

    python benchmarks/bench_learners.py [--points 1000] [--repeats 3] [--json PATH]

Every registered learner (``lmds.learners.names()``, so an installed third-party one too)
is built with its defaults on the same 3-D linear DS and measured in this one process,
one after the other, on the same data (machines here are noisy: compare the ratios):

1. learning: ``add_demonstration`` of the same wavy 3-D demonstration (``--points``
   pairs), then of a second, shifted one (the cost of a correction on top of data);
   the points kept after each;
2. query: single-point ``velocity(x)`` (mean over 2000 calls at the data) and
   ``velocity_batch`` per point (2000 points), after learning.

Times are the best of ``--repeats`` runs (each from a fresh learner).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from lmds import LinearDS
from lmds.learners import make, names

D = 3


def demonstration(
    n: int, rng: np.random.Generator, shift: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A wavy 3-D path to the origin [u] and its velocity [u/s], (n, 3) each."""
    t = np.linspace(0.0, 1.0, n)
    X = np.stack(
        [
            (0.4 + shift) * (1 - t) * np.cos(6 * t),
            (0.4 + shift) * (1 - t) * np.sin(6 * t),
            0.2 * (1 - t) + 0.02 * np.sin(25 * t),
        ],
        axis=1,
    )
    X += rng.normal(scale=1e-4, size=X.shape)
    V = np.gradient(X, t, axis=0) / 8.0
    return X, V


def measure(name: str, n: int, repeats: int, seed: int = 0) -> dict[str, Any]:
    """Learning and query figures of one learner (see the module docstring)."""
    rng = np.random.default_rng(seed)
    first = demonstration(n, rng)
    second = demonstration(n, rng, shift=0.05)
    original = LinearDS(np.zeros(D), gain=1.0)
    learn1, learn2 = [], []
    model: Any = None
    kept1 = kept2 = 0
    for _ in range(repeats):
        model = make(name, original)
        t0 = time.perf_counter()
        kept1 = int(model.add_demonstration(*first))
        t1 = time.perf_counter()
        kept2 = int(model.add_demonstration(*second))
        t2 = time.perf_counter()
        learn1.append(t1 - t0)
        learn2.append(t2 - t1)
    Q = np.concatenate([first[0], second[0]])[:: max(1, (2 * n) // 2000)][:2000]
    model.velocity(Q[0])  # warm
    single = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in Q:
            model.velocity(q)
        single.append((time.perf_counter() - t0) / len(Q))
    batch = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.velocity_batch(Q)
        batch.append((time.perf_counter() - t0) / len(Q))
    return {
        "learner": name,
        "pairs": n,
        "learn_first_s": min(learn1),
        "kept_first": kept1,
        "learn_second_s": min(learn2),
        "kept_total": int(model.n_points),
        "kept_second": kept2,
        "velocity_us": 1e6 * min(single),
        "velocity_batch_us_per_point": 1e6 * min(batch),
        "queries": len(Q),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000, help="pairs per demonstration")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--learners", help="comma-separated learners (default: all)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = parser.parse_args(argv)
    chosen = args.learners.split(",") if args.learners else names()
    print(
        f"{'learner':<12} {'learn 1st [ms]':>14} {'kept':>5} {'learn 2nd [ms]':>14} "
        f"{'kept':>5} {'velocity [us]':>13} {'batch [us/pt]':>13}"
    )
    rows = []
    for name in chosen:
        r = measure(name, args.points, args.repeats)
        rows.append(r)
        print(
            f"{name:<12} {r['learn_first_s'] * 1e3:>14.1f} {r['kept_first']:>5d} "
            f"{r['learn_second_s'] * 1e3:>14.1f} {r['kept_second']:>5d} "
            f"{r['velocity_us']:>13.1f} {r['velocity_batch_us_per_point']:>13.2f}",
            flush=True,
        )
    if args.json:
        from lmds._io import atomic_write_bytes

        atomic_write_bytes(args.json, json.dumps({"results": rows}, indent=1).encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

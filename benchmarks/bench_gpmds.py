"""GP-MDS speed benchmark: prints figures, asserts nothing.

    python benchmarks/bench_gpmds.py [--json PATH]

Measured side by side in one process (machines here are noisy, so compare the
ratios, not absolute times across runs):

1. Sparse selection over one 1000-point 3-D demonstration: ``add_demonstration``
   (rank-one Cholesky appends) against a baseline that refactorises the kept
   points for every candidate, as the reference implementations do. Both keep the
   same points (checked).
2. 1000 points added one at a time with a query after each: ``add_points`` of one
   pair + ``velocity`` against refactorising after every added point.
3. Single-point ``velocity(x)`` at N = 10, 50, 200, 1000 training points (3-D).
4. ``velocity_batch`` per point at N = 1000.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from lmds import GPMDS, LinearDS

D = 3


def demonstration(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A wavy 3-D path to the origin [m] and its velocity [m/s]."""
    t = np.linspace(0.0, 1.0, n)
    X = np.stack(
        [
            0.4 * (1 - t) * np.cos(6 * t),
            0.4 * (1 - t) * np.sin(6 * t),
            0.2 * (1 - t) + 0.02 * np.sin(25 * t),
        ],
        axis=1,
    )
    X += rng.normal(scale=1e-4, size=X.shape)
    V = np.gradient(X, t, axis=0) / 8.0
    return X, V


def new_model() -> GPMDS:
    return GPMDS(
        LinearDS(np.zeros(D), gain=1.0),
        lengthscale=0.03,
        noise_var=0.01,
        angle_tol=0.05,
        speed_tol=0.05,
        min_attractor_distance=0.01,
    )


def refit_selection(model: GPMDS, X: np.ndarray, V: np.ndarray) -> np.ndarray:
    """The baseline: the same selection rule, refactorising K for every candidate."""
    idx, Y = model._shape.targets(X, V, unwrap="end")
    hp = model.hyperparameters
    p = model._p
    kept_x: list[np.ndarray] = []
    kept_y: list[np.ndarray] = []
    for j, i in enumerate(idx):
        if kept_x:
            A = np.array(kept_x)
            K = model._gp.kernel_matrix(A, A)
            K[np.diag_indices_from(K)] += hp.noise_var
            alpha = cho_solve(cho_factor(K, lower=True), np.array(kept_y))
            pred = model._gp.kernel_matrix(X[i : i + 1], A)[0] @ alpha
            d = pred[:p] - Y[j, :p]
            if np.sqrt(d @ d) <= hp.angle_tol and abs(pred[p] - Y[j, p]) <= hp.speed_tol:
                continue
        kept_x.append(X[i])
        kept_y.append(Y[j])
    return np.array(kept_x)


def one_at_a_time_refit(model: GPMDS, X: np.ndarray, V: np.ndarray) -> None:
    """The baseline: refactorise after each added point, then query."""
    idx, Y = model._shape.targets(X, V, unwrap="none")
    hp = model.hyperparameters
    f = model.original
    for m in range(1, len(idx) + 1):
        A = X[idx[:m]]
        K = model._gp.kernel_matrix(A, A)
        K[np.diag_indices_from(K)] += hp.noise_var
        alpha = cho_solve(cho_factor(K, lower=True), Y[:m])
        x = X[idx[m - 1]]
        raw = model._gp.kernel_matrix(x[None], A)[0] @ alpha
        _ = (1 + raw[-1]) * f.velocity(x)


def timeit(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="also write the figures as JSON")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    out: dict[str, object] = {}

    X, V = demonstration(1000, rng)
    m = new_model()
    t_fast = timeit(lambda: new_model().add_demonstration(X, V))
    kept = m.add_demonstration(X, V)
    ref = refit_selection(new_model(), X, V)
    assert np.array_equal(ref, m.X), "baseline and incremental selection differ"
    t_base = timeit(lambda: refit_selection(new_model(), X, V), repeat=1)
    out["selection_1000"] = {
        "kept": kept,
        "incremental_s": t_fast,
        "refit_baseline_s": t_base,
        "speedup": t_base / t_fast,
    }
    print(
        f"selection over 1000 points ({kept} kept): incremental {t_fast * 1e3:.1f} ms, "
        f"refit-per-point {t_base * 1e3:.0f} ms, speed-up {t_base / t_fast:.0f}x"
    )

    Xs, Vs = demonstration(1000, rng)

    def one_by_one() -> None:
        mm = new_model()
        for i in range(len(Xs)):
            mm.add_points(Xs[i : i + 1], Vs[i : i + 1])
            mm.velocity(Xs[i])

    t_inc = timeit(one_by_one, repeat=1)
    t_ref = timeit(lambda: one_at_a_time_refit(new_model(), Xs, Vs), repeat=1)
    out["add_1000_query_each"] = {
        "incremental_s": t_inc,
        "refit_s": t_ref,
        "speedup": t_ref / t_inc,
    }
    print(
        f"1000 points one at a time, query after each: incremental {t_inc:.2f} s, "
        f"refit {t_ref:.2f} s, speed-up {t_ref / t_inc:.0f}x"
    )

    q_rng = np.random.default_rng(1)
    single: dict[str, float] = {}
    for n in (10, 50, 200, 1000):
        mm = new_model()
        P = q_rng.uniform(-0.3, 0.3, size=(n, D)) + [0.0, 0.0, 0.2]
        mm.add_points(P, q_rng.normal(size=(n, D)))
        Q = P[q_rng.integers(0, n, 2000)] + q_rng.normal(scale=0.01, size=(2000, D))

        def loop(mm=mm, Q=Q) -> None:
            for x in Q:
                mm.velocity(x)

        us = timeit(loop, repeat=5) / len(Q) * 1e6
        single[str(n)] = us
        print(f"velocity(x), N = {n:4d}: {us:6.1f} us per call")
    out["velocity_us"] = single
    Qb = q_rng.uniform(-0.3, 0.3, size=(20000, D)) + [0.0, 0.0, 0.2]
    us_b = timeit(lambda: mm.velocity_batch(Qb), repeat=5) / len(Qb) * 1e6
    out["velocity_batch_us_per_point_N1000"] = us_b
    print(f"velocity_batch, N = 1000: {us_b:.2f} us per point")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()

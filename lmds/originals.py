"""The original dynamical system f that a learner reshapes: a fixed law or one learned.

LMDS reshapes an original DS ``f`` that is already globally asymptotically stable at
the target. The paper's setting is an ``f`` learned from demonstrations by a stable
batch method (SEDS), then corrected locally by GP-MDS; the benchmark's default is the
simplest stable ``f``, a straight line to the target. :func:`fit_original` builds any
of :data:`ORIGINALS` from the demonstrations:

- ``linear``: ``f(x) = -gain (x - x*)``; the demonstrations are not used;
- ``seds``: SEDS (:func:`lmds.seds.fit_seds`) fitted to the demonstrations;
- ``lpv-ds``: LPV-DS (:func:`lmds.lpvds.fit_lpvds`) fitted to the demonstrations.

Each learned original is stable at ``x*`` by construction (its fit enforces the
Lyapunov conditions), so GP-MDS on it keeps its guarantee.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lmds._validation import as_point, as_points
from lmds.dynamics import DynamicalSystem, LinearDS
from lmds.exceptions import InvalidInputError, UnknownNameError

#: The kinds of original :func:`fit_original` builds; the first is the default.
ORIGINALS = ("linear", "seds", "lpv-ds")

#: Pairs within this distance of x* [u] are dropped before a learned kind's fit.
ATTRACTOR_TOL = 1e-6

#: The learned kinds' fit settings where they differ from the fitters' defaults. SEDS's
#: contraction margin (``A_k + A_k^T <= -2 margin I``, normalised units) is 0.1, not the
#: fitter's 1e-3: at 1e-3 the fit leaves regions away from the data where the field is
#: some 200 times slower than at the demos (speed / distance to x* down to 0.005 on
#: Saeghe and Sshape), and an arm driven by it stalls there (lasa-arm-v2, Saeghe: 2 of 6
#: evaluation starts); at 0.1 the slowest ratio is about 0.1 on the shapes measured, for a
#: held-out velocity error within about 20 % of the 1e-3 fit's. LPV-DS's default margin
#: shows no such region (slowest ratio 0.05-0.27 on the same shapes).
FIT_DEFAULTS: dict[str, dict[str, Any]] = {"seds": {"stability_margin": 0.1}, "lpv-ds": {}}


def check_original(kind: str) -> str:
    """``kind`` if it is one of :data:`ORIGINALS`, else :class:`UnknownNameError`."""
    if kind not in ORIGINALS:
        raise UnknownNameError(f"unknown original DS {kind!r}; valid: {', '.join(ORIGINALS)}")
    return kind


def fit_original(
    kind: str,
    X: np.ndarray,
    Xdot: np.ndarray,
    attractor: np.ndarray,
    *,
    gain: float = 1.0,
    seed: int = 0,
    **settings: Any,
) -> DynamicalSystem:
    """The original DS of ``kind``, learned from demonstration pairs where it learns.

    Args:
        kind: one of :data:`ORIGINALS`.
        X: demonstrated positions, shape (N, d) [u] (unused by ``linear``).
        Xdot: demonstrated velocities at X, shape (N, d) [u/s].
        attractor: the target x*, shape (d,) [u].
        gain: the gain of ``linear`` [1/s] (unused by the learned kinds).
        seed: seed of the learned kinds' initialisation (same seed, same model).
        **settings: further keyword arguments of the learned kind's fitter
            (:func:`lmds.seds.fit_seds` or :func:`lmds.lpvds.fit_lpvds`); they override
            :data:`FIT_DEFAULTS`.

    Returns:
        A :class:`lmds.DynamicalSystem` on R^d with attractor x*.

    Raises:
        UnknownNameError: ``kind`` is not one of :data:`ORIGINALS`.
        InvalidInputError: bad data, or settings given to ``linear``.
    """
    check_original(kind)
    a = np.asarray(attractor, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise InvalidInputError(f"attractor must have shape (d,), got shape {a.shape}")
    x_star = as_point(a, a.size, "attractor")
    if kind == "linear":
        if settings:
            raise InvalidInputError(
                f"the linear original takes only gain; got {', '.join(sorted(settings))}"
            )
        return LinearDS(x_star, gain=gain)
    X = as_points(X, x_star.size, "X")
    Xdot = as_points(Xdot, x_star.size, "Xdot")
    if X.shape[0] != Xdot.shape[0]:
        raise InvalidInputError(
            f"X and Xdot must have the same number of rows, got {X.shape[0]} and {Xdot.shape[0]}"
        )
    # Pairs at the target (a demo's last sample) carry no direction: the fitters refuse
    # them, so they are dropped here, as the learners drop them.
    keep = np.linalg.norm(X - x_star, axis=1) > ATTRACTOR_TOL
    X, Xdot = X[keep], Xdot[keep]
    settings = {**FIT_DEFAULTS[kind], **settings}
    if kind == "seds":
        from lmds.seds import fit_seds

        model, _ = fit_seds(X, Xdot, x_star, seed=seed, **settings)
    else:
        from lmds.lpvds import fit_lpvds

        model, _ = fit_lpvds(X, Xdot, x_star, seed=seed, **settings)
    return model

"""The settings of GP-MDS, declared once: :class:`GPMDSSettings`.

One frozen type holds the kernel, selection and modulation settings of GP-MDS. The GP
learners build from it (:class:`lmds.GPMDS`, its dense ablation, the additive GP, which
uses the kernel's part), the LASA benchmark nests it
(:class:`lmds.lasa_benchmark.LasaSettings`), and so do the arm tasks' configs (keys
``gpmds.lengthscale`` ...). Each field's unit and meaning are in its metadata
(:func:`setting_docs`), which ``lmds-bench list`` prints.

Units are the caller's: positions in [u], velocities in [u/s].
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from lmds.exceptions import InvalidInputError

__all__ = ["GPMDSSettings", "setting_docs"]


def _doc(unit: str, text: str) -> dict[str, str]:
    return {"unit": unit, "doc": text}


@dataclass(frozen=True)
class GPMDSSettings:
    """Kernel, selection and modulation settings of GP-MDS (defaults: the LASA benchmark's,
    for positions and velocities normalised to unit maximum norm).

    Attributes:
        lengthscale: kernel lengthscale l [u] (the squared-exponential lengthscale with the
            same curvature; the kernel's support is ~4.47 l in 2-D/3-D).
        signal_var: kernel signal variance sigma_f^2 (dimensionless).
        noise_var: observation noise variance sigma_n^2 (dimensionless).
        angle_tol: selection threshold on the rotation error [rad] (norm of the
            difference of rotation parameters), >= 0.
        speed_tol: selection threshold on the kappa error (>= 0), or None to select on
            the rotation only.
        min_attractor_distance: r0 [u], >= 0; training pairs closer than this to x* are
            dropped, and the modulation reaches full strength at this distance.
        kappa_floor: lower bound of kappa, in (-1, 0).
        identity_radius: M == I exactly for ``|x - x*| <= identity_radius`` [u]; None:
            ``min_attractor_distance / 2``; must be in [0, min_attractor_distance), or 0
            when min_attractor_distance is 0.
        kappa_max: training targets of kappa are clipped to [kappa_floor, kappa_max].
        max_speed: optional cap on |g(x)| [u/s] that keeps the direction; None: no cap.

    Raises:
        InvalidInputError: a value of the wrong type or out of its range (the message
            names the field and its valid range).
    """

    lengthscale: float = field(
        default=0.15, metadata=_doc("u", "kernel lengthscale; support ~4.47 l in 2-D/3-D")
    )
    signal_var: float = field(default=1.0, metadata=_doc("", "kernel signal variance"))
    noise_var: float = field(default=0.1, metadata=_doc("", "observation noise variance"))
    angle_tol: float = field(
        default=0.1, metadata=_doc("rad", "selection threshold on the rotation error")
    )
    speed_tol: float | None = field(
        default=0.2,
        metadata=_doc("", "selection threshold on the kappa error (None: rotation only)"),
    )
    min_attractor_distance: float = field(
        default=0.05, metadata=_doc("u", "pairs nearer x* are dropped")
    )
    kappa_floor: float = field(default=-0.9, metadata=_doc("", "lower bound of kappa, in (-1, 0)"))
    identity_radius: float | None = field(
        default=None,
        metadata=_doc("u", "M == I within it of x*; None: min_attractor_distance / 2"),
    )
    kappa_max: float = field(
        default=10.0, metadata=_doc("", "kappa targets clipped to [kappa_floor, kappa_max]")
    )
    max_speed: float | None = field(default=None, metadata=_doc("u/s", "optional speed cap"))

    def __post_init__(self) -> None:
        _number(self, "lengthscale", low=0.0, low_open=True)
        _number(self, "signal_var", low=0.0, low_open=True)
        _number(self, "noise_var", low=0.0, low_open=True)
        _number(self, "angle_tol", low=0.0)
        _number(self, "speed_tol", low=0.0, optional=True)
        _number(self, "min_attractor_distance", low=0.0)
        _number(self, "kappa_floor", low=-1.0, low_open=True, high=0.0)
        _number(self, "identity_radius", low=0.0, optional=True)
        _number(self, "kappa_max", low=0.0, low_open=True)
        _number(self, "max_speed", low=0.0, low_open=True, optional=True)
        r0, r_id = self.min_attractor_distance, self.identity_radius
        if r_id is not None and r0 == 0.0 and r_id != 0.0:
            raise InvalidInputError(
                f"identity_radius must be 0 when min_attractor_distance is 0, got {r_id}"
            )
        if r_id is not None and r0 > 0.0 and not r_id < r0:
            raise InvalidInputError(
                f"identity_radius must be in [0, min_attractor_distance={r0}) (the blend "
                f"between them must have non-zero width), got {r_id}"
            )

    def replace(self, **changes: Any) -> GPMDSSettings:
        """A copy with some fields changed.

        Raises:
            InvalidInputError: an unknown field (the message lists the valid ones) or a
                bad value.
        """
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            raise InvalidInputError(
                f"unknown GP-MDS setting(s) {', '.join(unknown)}; valid: {', '.join(self.names())}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-able dict, in declaration order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The field names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


def setting_docs(cls: type = GPMDSSettings) -> dict[str, tuple[str, str]]:
    """``{field: (unit, description)}`` from a settings dataclass's field metadata."""
    return {
        f.name: (f.metadata.get("unit", ""), f.metadata.get("doc", ""))
        for f in dataclasses.fields(cls)
    }


def _number(
    obj: Any,
    name: str,
    *,
    low: float,
    low_open: bool = False,
    high: float | None = None,
    optional: bool = False,
) -> None:
    """Check field ``name`` of ``obj`` is a finite number in range (or None if optional);
    store it as a float."""
    v = getattr(obj, name)
    rng = f"{'(' if low_open else '['}{low}, {'inf)' if high is None else f'{high})'}"
    if v is None and optional:
        return
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        kind = "a number or None" if optional else "a number"
        raise InvalidInputError(f"{name} must be {kind} in {rng}, got {v!r}")
    x = float(v)
    ok = math.isfinite(x) and (x > low if low_open else x >= low)
    if high is not None:
        ok = ok and x < high
    if not ok:
        raise InvalidInputError(f"{name} must be finite and in {rng}, got {v!r}")
    object.__setattr__(obj, name, x)

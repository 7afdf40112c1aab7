"""The learner registry: built-in learners and third-party ones from entry points.

A third-party distribution registers a learner in the entry-point group
``lmds_bench.learners``; the entry point's object is a factory
``factory(original, **settings) -> learner`` whose result satisfies
:class:`lmds.learners.Learner`. For example, in its ``pyproject.toml``::

    [project.entry-points."lmds_bench.learners"]
    my-learner = "my_package.module:make_learner"

The factory's keyword parameters (with defaults) are its settings; its docstring's
first line is its description. Built-in names take precedence over entry points
of the same name. Entry points are read at each call, so a distribution installed
(or put on ``sys.path``) after import is seen.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from lmds.dynamics import DynamicalSystem
from lmds.exceptions import LearnerLoadError, UnknownLearnerError
from lmds.learners.protocol import Learner
from lmds.settings import setting_docs

#: The entry-point group third-party learners register in.
ENTRY_POINT_GROUP = "lmds_bench.learners"


@dataclass(frozen=True)
class SettingInfo:
    """One setting of a learner.

    Attributes:
        name: keyword name.
        default: default value (JSON-able).
        type: the annotation as text, e.g. ``"float | None"``.
        unit: unit as text, e.g. ``"u"``, ``"rad"``, ``"(u/s)^2"``; ``""`` if unknown
            or dimensionless.
        doc: a short description (may be empty).
    """

    name: str
    default: Any
    type: str
    unit: str
    doc: str

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict of the fields."""
        return {
            "name": self.name,
            "default": self.default,
            "type": self.type,
            "unit": self.unit,
            "doc": self.doc,
        }


@dataclass(frozen=True)
class LearnerInfo:
    """What :func:`describe` returns: a learner's description and settings.

    Attributes:
        name: registry name.
        summary: one-line description.
        settings: the settings, in the factory's order.
        source: ``"lmds"`` for built-ins, else ``"<distribution> <version>"``.
        accepts_any_setting: True if the factory takes ``**kwargs`` (settings are
            then not checked by name here).
    """

    name: str
    summary: str
    settings: tuple[SettingInfo, ...]
    source: str
    accepts_any_setting: bool = False

    def defaults(self) -> dict[str, Any]:
        """Setting name -> default."""
        return {s.name: s.default for s in self.settings}

    def format(self) -> str:
        """Text for ``lmds-bench list``: the name and summary, then one line per setting."""
        src = "" if self.source == "lmds" else f" [{self.source}]"
        lines = [f"{self.name}{src}: {self.summary}"]
        for s in self.settings:
            unit = f" [{s.unit}]" if s.unit else ""
            doc = f"  {s.doc}" if s.doc else ""
            lines.append(f"    {s.name}={s.default!r} ({s.type}){unit}{doc}")
        if self.accepts_any_setting:
            lines.append("    (also accepts other settings)")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return {
            "name": self.name,
            "summary": self.summary,
            "source": self.source,
            "settings": [s.to_dict() for s in self.settings],
            "accepts_any_setting": self.accepts_any_setting,
        }


# ---------------------------------------------------------------------------- built-ins
# Units and descriptions come from the settings' field metadata (lmds.settings); these
# are where the additive GP reads a field differently.
_ADDITIVE_UNITS: dict[str, tuple[str, str]] = {
    "signal_var": ("(u/s)^2", "prior variance of each residual component"),
    "noise_var": ("(u/s)^2", "observation noise variance"),
    "residual_tol": ("u/s", "selection threshold on the residual error"),
    "min_attractor_distance": ("u", "pairs nearer x* are dropped; h at full strength beyond"),
    "identity_radius": ("u", "g == f within it of x*; None: min_attractor_distance / 2"),
}

_GMR_UNITS: dict[str, tuple[str, str]] = {
    "n_components": ("", "Gaussian components"),
    "seed": ("", "seed of the EM initialisation"),
    "reg_covar": ("u^2, (u/s)^2", "added to the covariances' diagonals"),
    "n_iter": ("", "maximum EM iterations per fit"),
}


_SEDS_UNITS: dict[str, tuple[str, str]] = {
    "n_components": ("", "Gaussian components"),
    "objective": ("", "mse (velocity error) or likelihood (joint density)"),
    "seed": ("", "seed of the EM initialisation"),
    "max_iter": ("", "maximum L-BFGS-B iterations per fit"),
    "tol": ("", "L-BFGS-B relative reduction tolerance"),
    "reg_covar": ("", "added to the covariances' diagonals (normalised units)"),
    "stability_margin": ("", "A_k + A_k^T <= -2 margin I (normalised units)"),
}

_LPVDS_UNITS: dict[str, tuple[str, str]] = {
    "n_components": ("", "Gaussian components K (fewer while there are < K (d + 1) pairs)"),
    "seed": ("", "seed of the EM initialisation"),
    "eps": ("", "stability margin, normalised: A_k^T P + P A_k <= -eps (s_v / s_x) I"),
    "reg_covar": ("", "added to the covariances' diagonals, relative to s_x^2"),
    "n_iter": ("", "maximum EM iterations per fit"),
    "max_gmm_points": ("", "the EM runs on at most this many pairs (evenly subsampled)"),
    "min_attractor_distance": ("u", "pairs at or nearer x* are dropped"),
    "solver": ("", "SDP solver: CLARABEL or SCS"),
}


@dataclass(frozen=True)
class _Builtin:
    factory: Callable[..., Any]
    summary: str
    units: Mapping[str, tuple[str, str]]
    hidden: frozenset[str] = frozenset()


def _builtins() -> dict[str, _Builtin]:
    from lmds.gpmds import GPMDS
    from lmds.learners.additive_gp import AdditiveGP
    from lmds.learners.baselines import DenseGPMDS, NoLearning
    from lmds.learners.gmr_learner import GMRLearner
    from lmds.learners.lpvds_learner import LPVDSLearner
    from lmds.learners.seds_learner import SEDSLearner

    return {
        "gpmds": _Builtin(
            GPMDS,
            "GP-MDS (Kronander et al. 2015): xdot = (1 + kappa) R(theta) f, sparse selection; "
            "no spurious attractor by construction",
            {},
        ),
        "gpmds-dense": _Builtin(
            DenseGPMDS,
            "GP-MDS keeping every valid pair (no selection): the selection ablation; "
            "stability as GP-MDS",
            {},
            frozenset({"angle_tol", "speed_tol"}),  # fixed at 0
        ),
        "additive-gp": _Builtin(
            AdditiveGP,
            "xdot = f + b h, h a compact-support GP on velocity residuals (Saveriano & Lee "
            "family); bounded, no guarantee against spurious attractors",
            _ADDITIVE_UNITS,
        ),
        "gmr": _Builtin(
            GMRLearner,
            "Gaussian mixture regression re-fitted on all data after each demonstration "
            "(gmr library); no stability guarantee",
            _GMR_UNITS,
        ),
        "seds": _Builtin(
            SEDSLearner,
            "SEDS (Khansari-Zadeh & Billard 2011) re-fitted on all data after each "
            "demonstration; every A_k + A_k^T negative definite: globally stable at x* by "
            "construction",
            _SEDS_UNITS,
        ),
        "lpv-ds": _Builtin(
            LPVDSLearner,
            "LPV-DS (Figueroa & Billard 2018, EM-GMM variant) re-fitted on all data after "
            "each demonstration; globally stable by a Lyapunov certificate",
            _LPVDS_UNITS,
        ),
        "none": _Builtin(NoLearning, "the original DS alone; learns nothing", {}),
    }


#: Names of the built-in learners, the default first.
BUILTIN_NAMES = ("gpmds", "gpmds-dense", "additive-gp", "gmr", "seds", "lpv-ds", "none")


def _settings_of(
    factory: Callable[..., Any],
    units: Mapping[str, tuple[str, str]],
    hidden: frozenset[str] = frozenset(),
) -> tuple[tuple[SettingInfo, ...], bool]:
    """Settings from the factory's keyword parameters after the first (the original DS).

    A factory with a ``settings_type`` (a dataclass such as :class:`lmds.GPMDSSettings`,
    taken as its ``settings`` argument or field by field as keywords) has that type's
    fields as settings (those of ``SETTINGS_USED`` if it declares them), their units and
    descriptions from the fields' metadata unless ``units`` names them, then its own
    keyword parameters.
    """
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return (), True
    out: list[SettingInfo] = []
    settings_type = getattr(factory, "settings_type", None)
    if settings_type is not None and dataclasses.is_dataclass(settings_type):
        used = getattr(factory, "SETTINGS_USED", None)
        docs = setting_docs(settings_type)
        for f in dataclasses.fields(settings_type):
            if f.name in hidden or (used is not None and f.name not in used):
                continue
            typ = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
            unit, doc = units.get(f.name, docs.get(f.name, ("", "")))
            out.append(SettingInfo(f.name, f.default, typ, unit, doc))
    params = list(sig.parameters.values())
    any_kw = False
    for p in params[1:]:
        if p.kind is p.VAR_KEYWORD:
            any_kw = settings_type is None
            continue
        if settings_type is not None and p.name == "settings":
            continue
        if p.kind is p.VAR_POSITIONAL or p.default is p.empty or p.name in hidden:
            continue
        ann = p.annotation
        if ann is p.empty:
            typ = ""
        else:
            typ = ann if isinstance(ann, str) else getattr(ann, "__name__", str(ann))
        unit, doc = units.get(p.name, ("", ""))
        out.append(SettingInfo(p.name, p.default, typ, unit, doc))
    return tuple(out), any_kw


# ---------------------------------------------------------------------------- entry points
def _entry_points() -> dict[str, list[importlib.metadata.EntryPoint]]:
    found: dict[str, list[importlib.metadata.EntryPoint]] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, []).append(ep)
    return found


def _dist_label(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "an unknown distribution"
    return f"{dist.metadata['Name']} {dist.version}"


def names() -> list[str]:
    """The registered learner names: the built-ins, then third-party ones (sorted).

    Reads the entry points' names only, so a broken third-party learner does not
    stop this; it fails with :class:`LearnerLoadError` when described or made.
    """
    extra = sorted(n for n in _entry_points() if n not in BUILTIN_NAMES)
    return [*BUILTIN_NAMES, *extra]


def _resolve(name: str) -> tuple[Callable[..., Any], LearnerInfo]:
    if not isinstance(name, str):
        raise UnknownLearnerError(f"learner name must be a string, got {name!r}")
    if name in BUILTIN_NAMES:
        b = _builtins()[name]
        settings, any_kw = _settings_of(b.factory, b.units, b.hidden)
        return b.factory, LearnerInfo(name, b.summary, settings, "lmds", any_kw)
    eps = _entry_points().get(name)
    if not eps:
        raise UnknownLearnerError(f"unknown learner {name!r}; valid: {', '.join(names())}")
    if len(eps) > 1:
        raise LearnerLoadError(
            f"learner {name!r} is registered by several distributions: "
            f"{', '.join(_dist_label(e) for e in eps)}; uninstall all but one"
        )
    ep = eps[0]
    src = _dist_label(ep)
    try:
        factory = ep.load()
    except Exception as exc:
        raise LearnerLoadError(
            f"learner {name!r} from distribution {src} ({ep.value}) cannot be loaded: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    if not callable(factory):
        raise LearnerLoadError(
            f"learner {name!r} from distribution {src}: {ep.value} is not callable "
            "(expected factory(original, **settings) -> learner)"
        )
    doc = inspect.getdoc(factory) or ""
    summary = doc.strip().splitlines()[0] if doc.strip() else f"(from {src})"
    settings, any_kw = _settings_of(factory, {})
    return factory, LearnerInfo(name, summary, settings, src, any_kw)


def describe(name: str) -> LearnerInfo:
    """A learner's one-line description and settings (defaults, types, units).

    Raises:
        UnknownLearnerError: the name is not registered (the message lists the valid ones).
        LearnerLoadError: a third-party entry point cannot be loaded.
    """
    return _resolve(name)[1]


def resolve_settings(name: str, **settings: Any) -> dict[str, Any]:
    """The settings a learner is built with: its defaults updated by ``settings``.

    Raises:
        UnknownLearnerError: unknown learner, or a setting it does not have.
    """
    info = describe(name)
    _check_settings(info, settings)
    return {**info.defaults(), **settings}


def _check_settings(info: LearnerInfo, settings: Mapping[str, Any]) -> None:
    if info.accepts_any_setting:
        return
    valid = [s.name for s in info.settings]
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise UnknownLearnerError(
            f"learner {info.name!r} has no setting(s) {', '.join(unknown)}; "
            f"valid: {', '.join(valid) if valid else '(none)'}"
        )


def make(name: str, original: DynamicalSystem, **settings: Any) -> Learner:
    """Build a registered learner around the original dynamics.

    Args:
        name: a name from :func:`names`.
        original: the original dynamics f (an :class:`lmds.DynamicalSystem`).
        **settings: the learner's settings (see :func:`describe`); others keep
            their defaults.

    Returns:
        The learner, satisfying :class:`lmds.learners.Learner`.

    Raises:
        UnknownLearnerError: unknown learner or setting (the message lists the valid ones).
        LearnerLoadError: a third-party learner cannot be loaded, or its factory
            fails or returns something that is not a Learner.
        InvalidInputError: a built-in learner rejects a setting's value.
    """
    factory, info = _resolve(name)
    _check_settings(info, settings)
    if info.source == "lmds":
        return factory(original, **settings)
    try:
        learner = factory(original, **settings)
    except Exception as exc:
        from lmds.exceptions import LMDSError

        if isinstance(exc, LMDSError):
            raise
        raise LearnerLoadError(
            f"learner {name!r} from distribution {info.source} failed to build: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(learner, Learner):
        missing = [
            m
            for m in (
                "dim",
                "attractor",
                "n_points",
                "velocity",
                "velocity_batch",
                "add_demonstration",
            )
            if not hasattr(learner, m)
        ]
        raise LearnerLoadError(
            f"learner {name!r} from distribution {info.source} returned a "
            f"{type(learner).__name__}, which lacks {', '.join(missing)} of the Learner protocol"
        )
    return learner


def format_catalogue() -> str:
    """Every registered learner, described as by :meth:`LearnerInfo.format` (for ``list``).

    A third-party learner that cannot be loaded is listed with the reason, and
    does not stop the others.
    """
    blocks = []
    for n in names():
        try:
            blocks.append(describe(n).format())
        except LearnerLoadError as exc:
            blocks.append(f"{n}: UNAVAILABLE: {exc}")
    return "\n".join(blocks)

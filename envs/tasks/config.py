"""Task configs: frozen dataclasses, overridden by ``key=value`` pairs with type checks."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Any, TypeVar

from envs.exceptions import ConfigError

__all__ = ["config_keys", "config_to_dict", "key_names", "load_overrides", "override"]

C = TypeVar("C")


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    return float(value)


def _coerce(value: Any, default: Any, key: str) -> Any:
    """``value`` converted to the type of ``default`` (the field's default), or ConfigError."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        return _number(value, key)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be a string, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {value!r}")
        if default and isinstance(default[0], tuple):  # a list of vectors
            n = len(default[0])
            out = []
            for i, item in enumerate(value):
                if not isinstance(item, (list, tuple)) or len(item) != n:
                    raise ConfigError(f"{key}[{i}] must be a list of {n} numbers, got {item!r}")
                out.append(tuple(_number(v, f"{key}[{i}]") for v in item))
            if not out:
                raise ConfigError(f"{key} must not be empty")
            return tuple(out)
        if default and isinstance(default[0], str):
            if not all(isinstance(v, str) for v in value):
                raise ConfigError(f"{key} must be a list of strings, got {value!r}")
            return tuple(value)
        if default and isinstance(default[0], int) and not isinstance(default[0], bool):
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                raise ConfigError(f"{key} must be a list of integers, got {value!r}")
            return tuple(value)
        if len(value) != len(default):
            raise ConfigError(f"{key} must be a list of {len(default)} numbers, got {value!r}")
        return tuple(_number(v, f"{key}[{i}]") for i, v in enumerate(value))
    if default is None:  # optional vector: None or 3 numbers
        if value is None:
            return None
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise ConfigError(f"{key} must be null or a list of 3 numbers, got {value!r}")
        return tuple(_number(v, f"{key}[{i}]") for i, v in enumerate(value))
    raise ConfigError(f"{key} cannot be overridden")  # pragma: no cover


def _nested(cls: type) -> dict[str, type]:
    """The fields of config class ``cls`` that are settings dataclasses themselves
    (``gpmds``, ``teacher``): name -> their type."""
    defaults = cls()
    return {
        f.name: type(getattr(defaults, f.name))
        for f in dataclasses.fields(cls)
        if dataclasses.is_dataclass(getattr(defaults, f.name))
    }


def key_names(cls: type) -> list[str]:
    """Every override key of config class ``cls``, in field order: a plain field's name,
    ``group.field`` for the fields of a nested settings group (``gpmds.lengthscale``),
    except the keys the class fixes (``cls.fixed_keys``)."""
    nested = _nested(cls)
    fixed = getattr(cls, "fixed_keys", {})
    out: list[str] = []
    for f in dataclasses.fields(cls):
        if f.name in nested:
            out += [f"{f.name}.{g.name}" for g in dataclasses.fields(nested[f.name])]
        else:
            out.append(f.name)
    return [k for k in out if k not in fixed]


def _flatten(overrides: dict[str, Any], nested: dict[str, type]) -> dict[str, Any]:
    """``{"gpmds": {"lengthscale": 0.05}}`` as ``{"gpmds.lengthscale": 0.05}``."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in nested and isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def _hint(key: str, valid: list[str]) -> str:
    """A "did you mean" for a key that moved into a group (``lengthscale`` ->
    ``gpmds.lengthscale``, ``teacher_speed`` -> ``teacher.speed``)."""
    for k in valid:
        group, _, name = k.partition(".")
        if name and key in (name, f"{group}_{name}"):
            return f" (did you mean {k}?)"
    return ""


def override(config: C, overrides: dict[str, Any] | None) -> C:
    """A copy of the frozen dataclass ``config`` with fields replaced, each type-checked.

    Args:
        config: a frozen config dataclass instance.
        overrides: key -> new value (JSON types: numbers, strings, booleans, lists), the
            keys of :func:`key_names`: a field's name, or ``group.field`` for a field of
            a nested settings group (``gpmds.lengthscale``, ``teacher.speed``; a group
            may also be given as an object, ``{"gpmds": {"lengthscale": 0.05}}``).
            Values are converted to the type of the field's default.

    Returns:
        The new config (its ``__post_init__`` validation has run).

    Raises:
        ConfigError: an unknown key (the message lists the valid ones), a wrong type, a
            non-finite number, or a value the config rejects.
    """
    if not overrides:
        return config
    cls = type(config)
    nested = _nested(cls)
    overrides = _flatten(overrides, nested)
    valid = key_names(cls)
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        fixed = getattr(cls, "fixed_keys", {})
        if unknown[0] in fixed:
            raise ConfigError(f"{unknown[0]} cannot be set: {fixed[unknown[0]]}")
        raise ConfigError(
            f"unknown config key(s) {', '.join(unknown)}{_hint(unknown[0], valid)} for "
            f"{cls.__name__}; valid: {', '.join(valid)}"
        )
    defaults = cls()  # type: ignore[call-arg]
    values: dict[str, Any] = {}
    groups: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        group, _, name = key.partition(".")
        if name:
            f = {g.name: g for g in dataclasses.fields(nested[group])}[name]
            default = getattr(getattr(defaults, group), name)
            groups.setdefault(group, {})[name] = _coerce_field(value, default, f, key)
        else:
            values[key] = _coerce(value, getattr(defaults, key), key)
    for group, changes in groups.items():
        try:
            values[group] = dataclasses.replace(getattr(config, group), **changes)
        except (ConfigError, ValueError, TypeError) as exc:  # the group's own check,
            raise ConfigError(f"{group}.{exc}") from exc  # whose message starts with the field
    return dataclasses.replace(config, **values)  # type: ignore[type-var]


def _coerce_field(value: Any, default: Any, f: dataclasses.Field, key: str) -> Any:
    """As :func:`_coerce`, where a field annotated ``float | None`` also takes null."""
    optional = "None" in str(f.type)
    if value is None and optional:
        return None
    if default is None:
        return _number(value, key)
    return _coerce(value, default, key)


def config_to_dict(config: Any) -> dict[str, Any]:
    """The config as JSON-able values (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def _type_name(default: Any) -> str:
    """What ``--set`` accepts for a field, named from its default (as :func:`_coerce` checks)."""
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, (int, float, str)):
        return type(default).__name__
    if default is None:
        return "3 numbers or null"
    if isinstance(default, tuple):
        if default and isinstance(default[0], tuple):
            return f"list of {len(default[0])}-vectors"
        if default and isinstance(default[0], str):
            return "list of str"
        if default and isinstance(default[0], int) and not isinstance(default[0], bool):
            return "list of int"
        return f"{len(default)} numbers"
    return type(default).__name__


def _attribute_docs(cls: type) -> dict[str, str]:
    """Field -> description from the ``Attributes`` sections of ``cls`` and its bases."""
    import inspect
    import re

    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        doc = inspect.cleandoc(klass.__dict__.get("__doc__") or "")
        state = "before"  # -> "header" (the Attributes line, maybe wrapped) -> "body"
        current: list[str] = []
        pending: list[str] = []  # names on a wrapped "a, b," line
        for line in doc.splitlines():
            if state == "before":
                if line.startswith("Attributes"):
                    state = "header"
                if state == "header" and line.rstrip().endswith(":"):
                    state = "body"
                continue
            if state == "header":
                if line.rstrip().endswith(":"):
                    state = "body"
                continue
            names = re.match(r"^    ([\w, ]+?):\s(.*)$", line)
            wrapped = re.match(r"^    ([\w, ]+),$", line)
            if names:
                current = pending + [n.strip() for n in names.group(1).split(",")]
                pending = []
                for n in current:
                    out[n] = names.group(2).strip()
            elif wrapped:
                pending += [n.strip() for n in wrapped.group(1).split(",")]
            elif line.startswith("        ") and current:
                for n in current:
                    out[n] += " " + line.strip()
            else:
                break
    return {k: re.sub(r":\w+:`~?([^`]+)`", r"\1", v).replace("``", "") for k, v in out.items()}


def config_keys(cls: type) -> list[str]:
    """One line per override key of a config class: ``key: type = default  meaning [unit]``.

    The default is printed as JSON (the form ``--set key=VALUE`` takes: ``null``,
    ``[0.5, 0.1, 0.3]``, ``"online"``); the meaning and unit come from the class's
    ``Attributes`` docstring section (and its bases'), a nested group's from its own
    class (field metadata or ``Attributes``).
    """
    defaults = cls()
    docs = _attribute_docs(cls)
    nested = _nested(cls)
    for group, sub in nested.items():
        sub_docs = _attribute_docs(sub)
        for f in dataclasses.fields(sub):
            text = sub_docs.get(f.name) or f.metadata.get("doc", "")
            unit = f.metadata.get("unit", "")
            docs[f"{group}.{f.name}"] = text + (f" [{unit}]" if unit and "[" not in text else "")
    lines = []
    for key in key_names(cls):
        group, _, name = key.partition(".")
        value = getattr(getattr(defaults, group), name) if name else getattr(defaults, key)
        shown = json.dumps(list(value) if isinstance(value, tuple) else value)
        shown = shown.replace("], [", "],[") if len(shown) > 60 else shown
        if len(shown) > 60:
            shown = shown[:57] + "..."
        text = docs.get(key, "")
        typ = _type_name(value)
        if name and value is None:
            typ = "float or null"
        lines.append(f"{key}: {typ} = {shown}" + (f"  {text}" if text else ""))
    return lines


def load_overrides(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read overrides from a JSON file holding one object of ``key: value`` pairs.

    Raises:
        ConfigError: the file is missing, not JSON, or not an object.
    """
    try:
        with open(path) as fh:
            data = json.load(fh, parse_constant=_reject_constant)
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a JSON object of key: value pairs")
    return data


def _reject_constant(name: str) -> Any:
    raise ConfigError(f"non-finite number {name} in config")

"""Configs from YAML: one loader for ``mvcap train CONFIG`` and ``mvcap run --config FILE``.

A config is a mapping of sections; each section maps onto one frozen dataclass whose defaults are the only
statement of the defaults. An unknown section or key is an error that names it and lists the known ones;
a value of the wrong type is an error that names the key and the expected type (YAML reads ``3e-4`` as a
string: numbers are coerced). ``SECTION.KEY=VALUE`` overrides are parsed as YAML.
"""

from __future__ import annotations

import dataclasses
from dataclasses import fields
from pathlib import Path
from typing import Any, Iterable

from mvcap.errors import MvcapInputError


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """The top-level mapping of the YAML file ``path`` (empty file: {}); ``what`` names it in errors."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except OSError as e:
        raise MvcapInputError(f"{path}: cannot read the {what} ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise MvcapInputError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(data, dict):
        raise MvcapInputError(f"{path}: expected a mapping of sections at the top level of the {what}, got {type(data).__name__}")
    return data


def coerce(f: dataclasses.Field, value: Any, where: str) -> Any:
    """Check a value against the field's default type (YAML reads 3e-4 as a string); lists become tuples."""
    default = f.default if f.default is not dataclasses.MISSING else None
    if isinstance(value, list):
        value = tuple(value)
    try:
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError
        elif isinstance(default, float):
            value = float(value)
        elif isinstance(default, int) and not isinstance(value, bool):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            value = int(value) if isinstance(value, str) else value
            if not isinstance(value, int):
                raise ValueError
        elif isinstance(default, tuple) and not isinstance(value, tuple):
            raise ValueError
        elif isinstance(default, str) and isinstance(value, int) and not isinstance(value, bool):
            value = str(value)  # person: 1
    except (TypeError, ValueError):
        raise MvcapInputError(f"{where}: key '{f.name}' = {value!r} (expected a {type(default).__name__})") from None
    return value


def section(cls, data: Any, where: str, build=None):
    """The dataclass ``cls`` from the mapping ``data`` (keys checked and coerced); ``build(values)`` makes it
    (default ``cls(**values)``). A bad value's error is prefixed with ``where`` (file and section)."""
    if not isinstance(data, dict):
        raise MvcapInputError(f"{where}: expected a mapping of keys to values, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise MvcapInputError(f"{where}: unknown key(s) {', '.join(unknown)} (expected some of: {', '.join(sorted(known))})")
    values = {k: coerce(known[k], v, where) for k, v in data.items()}
    try:
        return build(values) if build is not None else cls(**values)
    except MvcapInputError as e:  # a bad value: say which file and section it came from
        raise MvcapInputError(str(e) if str(e).startswith(where) else f"{where}: {e}") from None


def apply_overrides(data: dict[str, Any], overrides: Iterable[str], sections: Iterable[str], example: str) -> dict[str, Any]:
    """``SECTION.KEY=VALUE`` items (values parsed as YAML) written into ``data`` (changed and returned)."""
    import yaml

    sections = tuple(sections)
    for item in overrides:
        key, sep, value = item.partition("=")
        sec, dot, name = key.partition(".")
        if not sep or not dot:
            raise MvcapInputError(f"override '{item}': expected SECTION.KEY=VALUE (e.g. {example})")
        if sec not in sections:
            raise MvcapInputError(f"override '{item}': unknown section '{sec}' (expected one of {', '.join(sections)})")
        data.setdefault(sec, {})[name] = yaml.safe_load(value)
    return data


def check_sections(data: dict[str, Any], sections: Iterable[str], source: str) -> None:
    """An unknown top-level section is an error naming it."""
    sections = tuple(sections)
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise MvcapInputError(f"{source}: unknown section(s) {', '.join(unknown)} (expected: {', '.join(sections)})")

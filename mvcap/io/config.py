"""Configs from YAML: one loader for ``mvcap train CONFIG`` and ``mvcap run --config FILE``.

A config is a mapping of sections; each section maps onto one frozen dataclass whose defaults are the only
statement of the defaults. An unknown section or key is an error that names it and lists the known ones;
a value of the wrong type is an error that names the file, the key and the expected type, and quotes the
value cut short (YAML reads ``3e-4`` as a string: numbers are coerced). Aliases are allowed within a bound
(:data:`MAX_EXPANDED_NODES`). ``SECTION.KEY=VALUE`` overrides are parsed as YAML.
"""

from __future__ import annotations

import dataclasses
from dataclasses import fields
from pathlib import Path
from typing import Any, Iterable

from mvcap.errors import MvcapInputError


#: the most nodes a config file may hold once its aliases (``*name``) are expanded: a run config holds a
#: few hundred; a "billion laughs" file of a few hundred bytes expands to billions
MAX_EXPANDED_NODES = 10_000
#: the most characters of a user's value quoted in a message
MAX_QUOTED_CHARS = 60


def short_repr(value: Any, limit: int = MAX_QUOTED_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (never expands a whole nested value: reprlib's bounds)."""
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset, r.maxstring, r.maxother = 3, 6, 6, 4, 6, limit, limit
    text = r.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def short_names(names: Iterable[Any], most: int = 8) -> str:
    """Names (keys, sections) for a message: each cut to 40 characters, at most ``most`` of them."""
    names = [str(n) for n in names]
    shown = ", ".join(n if len(n) <= 40 else n[:37] + "..." for n in names[:most])
    return shown + (f" ... ({len(names)} in all)" if len(names) > most else "")


def _expanded_nodes(root, limit: int) -> int | None:
    """How many nodes the composed YAML node ``root`` holds with every alias expanded (shared nodes counted
    once per use); None when that exceeds ``limit`` or an alias refers to a node that contains it."""
    import yaml

    sizes: dict[int, int] = {}
    on_path: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            if isinstance(node, yaml.SequenceNode):
                children = node.value
            elif isinstance(node, yaml.MappingNode):
                children = [n for pair in node.value for n in pair]
            else:
                children = []
            sizes[key] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[key] > limit:
                return None
            continue
        if key in sizes:
            continue
        if key in on_path:
            return None  # a node that contains itself: expands without end
        on_path.add(key)
        stack.append((node, True))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((c, False) for c in node.value if id(c) not in sizes)
        elif isinstance(node, yaml.MappingNode):
            stack.extend((c, False) for pair in node.value for c in pair if id(c) not in sizes)
    return sizes[id(root)]


def _bounded_loader(path: str | Path, limit: int):
    """A yaml.SafeLoader class that refuses a document expanding beyond ``limit`` nodes (aliases expanded)."""
    import yaml

    class BoundedSafeLoader(yaml.SafeLoader):
        def construct_document(self, node):
            if _expanded_nodes(node, limit) is None:
                raise MvcapInputError(
                    f"{path}: its aliases (*name) expand to more than {limit} values, or refer to themselves; nothing was read. "
                    "A config needs no more than a few hundred: write the values out, or use fewer aliases"
                )
            return super().construct_document(node)

    return BoundedSafeLoader


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """The top-level mapping of the YAML file ``path`` (empty file: {}); ``what`` names it in errors.

    Aliases are allowed while the document, with every alias expanded, holds at most
    :data:`MAX_EXPANDED_NODES` nodes (a "billion laughs" file is refused before it is built)."""
    import yaml

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise MvcapInputError(f"{path}: cannot read the {what} ({e.strerror}); check the path") from None
    except UnicodeDecodeError as e:
        raise MvcapInputError(
            f"{path}: the {what} is not UTF-8 text ({e.reason} at byte {e.start}); save it as UTF-8"
        ) from None
    try:
        data = yaml.load(text, Loader=_bounded_loader(path, MAX_EXPANDED_NODES)) or {}
    except yaml.YAMLError as e:
        raise MvcapInputError(f"{path}: not valid YAML ({str(e)[:300]})") from None
    except RecursionError:
        raise MvcapInputError(
            f"{path}: the {what} is nested too deeply to read (expected a mapping of sections of keys and values)"
        ) from None
    if not isinstance(data, dict):
        raise MvcapInputError(
            f"{path}: expected a mapping of sections at the top level of the {what} (lines of 'KEY: VALUE', e.g. 'calib: rig.yaml'), "
            f"got {type(data).__name__}"
        )
    return data


class _Mismatch(Exception):
    """A value that does not fit a field's type (turned into the MvcapInputError naming the key)."""


def field_types(cls) -> dict[str, Any]:
    """{field name: type} of the dataclass ``cls`` from its annotations ({} when they cannot be resolved:
    :func:`coerce` then checks against the defaults alone)."""
    import typing

    try:
        return typing.get_type_hints(cls)
    except (NameError, TypeError):
        return {}


def describe_type(hint: Any) -> str:
    """A type as a config message says it: ``Path | None`` -> "a path (text) or null"."""
    import types
    import typing
    from pathlib import PurePath

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args)
    if origin in (tuple, list):
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} values ({', '.join(describe_type(a) for a in args)})"
        return f"a list (each {describe_type(args[0])})" if args else "a list"
    if origin is dict:
        return f"a mapping (keys: {describe_type(args[0])}; values: {describe_type(args[1])})" if args else "a mapping"
    names = {
        bool: "true or false",
        int: "a whole number (int)",
        float: "a number (float)",
        str: "text (str)",
        type(None): "null",
    }
    if hint in names:
        return names[hint]
    if isinstance(hint, type) and issubclass(hint, PurePath):
        return "a path (text)"
    return f"a {getattr(hint, '__name__', str(hint))}"


def _typed(hint: Any, value: Any) -> Any:
    """``value`` checked against (and, for numbers written as text, converted to) ``hint``; raises _Mismatch.
    Lists become tuples where the type is a tuple. Types this does not know (a nested section) pass."""
    import types
    import typing
    from pathlib import PurePath

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _typed(a, value)
            except _Mismatch:
                continue
        raise _Mismatch
    if hint is type(None):
        if value is not None:
            raise _Mismatch
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise _Mismatch
        return value
    if hint in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise _Mismatch
        try:
            number = float(value)
            if hint is int:
                number = int(value) if isinstance(value, (int, str)) else int(number) if number.is_integer() else None
        except (ValueError, OverflowError):
            raise _Mismatch from None
        if number is None:
            raise _Mismatch
        return number
    if hint is str:
        if isinstance(value, int) and not isinstance(value, bool):
            return str(value)  # person: 1
        if not isinstance(value, str):
            raise _Mismatch
        return value
    if isinstance(hint, type) and issubclass(hint, PurePath):
        if not isinstance(value, (str, PurePath)):
            raise _Mismatch
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise _Mismatch
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise _Mismatch
            return tuple(_typed(a, v) for a, v in zip(args, value))
        items = [_typed(args[0], v) for v in value] if args else list(value)
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise _Mismatch
        if not args:
            return value
        return {_typed(args[0], k): _typed(args[1], v) for k, v in value.items()}
    return value


def coerce(f: dataclasses.Field, value: Any, where: str, hint: Any = None) -> Any:
    """Check a value against the field's type ``hint`` (its annotation, :func:`field_types`), or, without one,
    its default's type (YAML reads 3e-4 as a string: numbers written as text are converted); lists become
    tuples. A value that does not fit raises MvcapInputError naming ``where`` (the file and section), the
    key, the value (cut short) and the type expected."""
    default = f.default if f.default is not dataclasses.MISSING else None
    if hint is not None:
        try:
            return _typed(hint, value)
        except _Mismatch:
            raise MvcapInputError(
                f"{where}: key '{f.name}' = {short_repr(value)} (expected {describe_type(hint)})"
            ) from None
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
        raise MvcapInputError(
            f"{where}: key '{f.name}' = {short_repr(value)} (expected {describe_type(type(default))})"
        ) from None
    return value


def section(cls, data: Any, where: str, build=None):
    """The dataclass ``cls`` from the mapping ``data`` (keys checked and coerced); ``build(values)`` makes it
    (default ``cls(**values)``). A bad value's error is prefixed with ``where`` (file and section)."""
    if not isinstance(data, dict):
        raise MvcapInputError(
            f"{where}: expected a mapping of keys to values (indented 'KEY: VALUE' lines, or {{KEY: VALUE}}), got {type(data).__name__}"
        )
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known), key=str)
    if unknown:
        raise MvcapInputError(
            f"{where}: unknown key(s) {short_names(unknown)} (expected some of: {', '.join(sorted(known))})"
        )
    hints = field_types(cls)
    values = {k: coerce(known[k], v, where, hints.get(k)) for k, v in data.items()}
    try:
        return build(values) if build is not None else cls(**values)
    except MvcapInputError as e:  # a bad value: say which file and section it came from
        raise MvcapInputError(str(e) if str(e).startswith(where) else f"{where}: {e}") from None


def apply_overrides(
    data: dict[str, Any], overrides: Iterable[str], sections: Iterable[str], example: str, check_keys: bool = False
) -> dict[str, Any]:
    """``SECTION.KEY=VALUE`` items (values parsed as YAML) written into ``data`` (changed and returned).

    sections: the section names, or (``check_keys``) a mapping of each section to its keys, and then an unknown
    key is an error naming the override and the key (else the section's loader names it). A value that is not
    YAML, or a section of ``data`` that is not a mapping, is an error naming the override."""
    import yaml

    known = sections if check_keys else None
    sections = tuple(sections)
    for item in overrides:
        key, sep, value = item.partition("=")
        sec, dot, name = key.partition(".")
        shown = short_repr(item)[1:-1]
        if not sep or not dot:
            raise MvcapInputError(f"override '{shown}': expected SECTION.KEY=VALUE (e.g. {example})")
        if sec not in sections:
            raise MvcapInputError(
                f"override '{shown}': unknown section '{sec[:40]}' (expected one of {', '.join(sections)})"
            )
        if known is not None and name not in known[sec]:
            raise MvcapInputError(
                f"override '{shown}': unknown key '{name[:40]}' in section '{sec}' (expected one of: {', '.join(sorted(known[sec]))})"
            )
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            raise MvcapInputError(
                f"override '{shown}': the value is not YAML (quote text that holds ':', '#' or brackets)"
            ) from None
        target = data.setdefault(sec, {})
        if not isinstance(target, dict):
            raise MvcapInputError(
                f"override '{shown}': section '{sec}' of the config is not a mapping (expected indented 'KEY: VALUE' lines)"
            )
        target[name] = parsed
    return data


def check_sections(data: dict[str, Any], sections: Iterable[str], source: str) -> None:
    """An unknown top-level section is an error naming it."""
    sections = tuple(sections)
    unknown = sorted(set(data) - set(sections), key=str)
    if unknown:
        raise MvcapInputError(f"{source}: unknown section(s) {short_names(unknown)} (expected: {', '.join(sections)})")

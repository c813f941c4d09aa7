"""TOML -> frozen dataclass configs, validated on construction.

``from_mapping(cls, data, where)`` builds a (nested) dataclass from a mapping with cattrs (extra
keys forbidden; strict hooks so a string is no number and a bool no integer), and turns cattrs'
error tree into a one-line :class:`~letac.errors.ConfigError` naming the file, the table and the
field (``where`` is a prefix such as the file name). ``to_mapping`` is the inverse, used to
save the resolved config beside every output. Range checks belong in each dataclass's
``__post_init__`` (use :func:`require`).
"""

from __future__ import annotations

import collections.abc
import dataclasses
import enum
import os
import tempfile
import tomllib
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import cattrs
import tomli_w
from cattrs.errors import ClassValidationError, ForbiddenExtraKeysError

from letac.errors import ConfigError

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "dump_toml",
    "from_mapping",
    "load_toml",
    "require",
    "to_mapping",
]

T = TypeVar("T")


def require(condition: bool, message: str) -> None:
    """Raise ConfigError(message) unless ``condition`` holds (use in ``__post_init__``)."""
    if not condition:
        raise ConfigError(message)


def load_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file into a dict; a missing or malformed file is a ConfigError."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file; check the path") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc}); fix the syntax") from None


class _InvalidValueError(Exception):
    """A value our strict hooks refuse; the message reads after the field's path."""


def _strict_scalar(kind: type, expected: str) -> Callable[[Any, Any], Any]:
    """A cattrs hook taking only values of ``kind`` (TOML gives int for 1 and float for 1.0, so
    floats accept ints; bools, which are ints to Python, are refused for numbers)."""
    accepted: tuple[type, ...] = (int, float) if kind is float else (kind,)

    def hook(value: Any, tp: Any) -> Any:
        if isinstance(tp, type) and issubclass(tp, enum.Enum):  # StrEnum / IntEnum dispatch here too
            return _enum_hook(tp)(value, tp)
        if isinstance(value, bool) is not (kind is bool) or not isinstance(value, accepted):
            raise _InvalidValueError(f"expected {expected}, got {value!r}")
        return kind(value)

    return hook


def _literal_hook(tp: Any) -> Callable[[Any, Any], Any]:
    choices = typing.get_args(tp)

    def hook(value: Any, _tp: Any) -> Any:
        if value not in choices:
            raise _InvalidValueError(f"{value!r} is not one of {list(choices)}")
        return value

    return hook


def _enum_hook(tp: Any) -> Callable[[Any, Any], Any]:
    def hook(value: Any, _tp: Any) -> Any:
        try:
            return tp(value)
        except ValueError:
            raise _InvalidValueError(f"{value!r} is not one of {[m.value for m in tp]}") from None

    return hook


def _tuple_hook(tp: Any) -> Callable[[Any, Any], Any]:
    """Arrays only (not strings or tables), of the declared length (``tuple[X, ...]``: any)."""
    args = typing.get_args(tp)
    variadic = len(args) == 2 and args[1] is Ellipsis

    def hook(value: Any, _tp: Any) -> Any:
        if not isinstance(value, list | tuple):
            raise _InvalidValueError(f"expected an array, got {type(value).__name__}")
        if not variadic and len(value) != len(args):
            raise _InvalidValueError(f"expected {len(args)} values, got {len(value)}")
        types_ = [args[0]] * len(value) if variadic else list(args)
        return tuple(_item(t, v, f"[{i}]") for i, (t, v) in enumerate(zip(types_, value, strict=True)))

    return hook


def _dict_hook(tp: Any) -> Callable[[Any, Any], Any]:
    args = typing.get_args(tp)
    value_type = args[1] if len(args) == 2 else Any

    def hook(value: Any, _tp: Any) -> Any:
        if not isinstance(value, Mapping):
            raise _InvalidValueError(f"expected a table, got {type(value).__name__}")
        return {str(k): _item(value_type, v, f".{k}") for k, v in value.items()}

    return hook


class _ItemError(Exception):
    """An element of an array or table failed: ``suffix`` ("[2]", ".key") and the cause."""

    def __init__(self, suffix: str, cause: BaseException) -> None:
        super().__init__(suffix)
        self.suffix = suffix
        self.cause = cause


def _item(tp: Any, value: Any, suffix: str) -> Any:
    try:
        return _converter.structure(value, tp)
    except Exception as exc:
        raise _ItemError(suffix, exc) from None


def _is_dataclass_type(tp: Any) -> bool:
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


def _table_hook(tp: Any) -> Callable[[Any, Any], Any]:
    """Dataclasses come from tables only; the rest is cattrs' own (extra keys forbidden)."""
    inner = _converter.gen_structure_attrs_fromdict(tp)

    def hook(value: Any, _tp: Any) -> Any:
        if not isinstance(value, Mapping):
            raise _InvalidValueError(f"expected a table, got {type(value).__name__}")
        return inner(value, tp)

    return hook


_converter = cattrs.Converter(forbid_extra_keys=True, detailed_validation=True)
_SCALARS = ((float, "a number"), (int, "an integer"), (bool, "true or false"), (str, "a string"))
for _kind, _expected in _SCALARS:
    _converter.register_structure_hook(_kind, _strict_scalar(_kind, _expected))
_converter.register_structure_hook_factory(lambda tp: typing.get_origin(tp) is typing.Literal, _literal_hook)
_converter.register_structure_hook_factory(
    lambda tp: isinstance(tp, type) and issubclass(tp, enum.Enum), _enum_hook
)
_converter.register_structure_hook_factory(lambda tp: typing.get_origin(tp) is tuple, _tuple_hook)
_converter.register_structure_hook_factory(
    lambda tp: typing.get_origin(tp) in (dict, collections.abc.Mapping), _dict_hook
)
_converter.register_structure_hook_factory(_is_dataclass_type, _table_hook)


def _message(exc: BaseException, where: str) -> str:
    """The first failure inside a cattrs error tree as one line: ``where.path: what``."""
    if isinstance(exc, _ItemError):
        return _message(exc.cause, where + exc.suffix)
    if isinstance(exc, ClassValidationError):
        with_notes, without = exc.group_exceptions()
        if without:  # an extra key, or the class's own __post_init__ check
            return _message(without[0], where)
        sub, note = with_notes[0]
        if isinstance(sub, KeyError):
            return f"{where}: missing required key {note.name!r}"
        return _message(sub, f"{where}.{note.name}")
    if isinstance(exc, ForbiddenExtraKeysError):
        keys = sorted(f.name for f in dataclasses.fields(exc.cl) if f.init)
        return f"{where}: unknown key {sorted(exc.extra_fields)[0]!r}; valid keys are {', '.join(keys)}"
    if isinstance(exc, ConfigError):  # a range check (require) of that table
        msg = str(exc)
        return msg if msg.startswith(where) else f"{where}: {msg}"
    if isinstance(exc, _InvalidValueError):
        return f"{where}: {exc}"
    return f"{where}: {type(exc).__name__}: {exc}"


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "config") -> T:
    """Build dataclass ``cls`` from ``data`` (cattrs, unknown keys forbidden); unknown keys, wrong
    types and failed range checks raise a one-line ConfigError naming ``where`` and the field."""
    if not _is_dataclass_type(cls):
        raise TypeError(f"{cls!r} is not a dataclass type")
    try:
        return _converter.structure(data, cls)
    except Exception as exc:
        raise ConfigError(_message(exc, where)) from None


def to_mapping(obj: Any) -> Any:
    """Plain TOML/JSON-ready data (dicts, lists, numbers, strings) from a dataclass tree."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, tuple | list):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_mapping(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def dump_toml(obj: Any) -> str:
    """TOML text of a dataclass tree (``None`` values are left out, as TOML has no null)."""

    def drop_none(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: drop_none(x) for k, x in v.items() if x is not None}
        if isinstance(v, list):
            return [drop_none(x) for x in v]
        return v

    return tomli_w.dumps(drop_none(to_mapping(obj)))

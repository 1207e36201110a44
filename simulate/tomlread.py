"""Validated reading of TOML input files (crankshafts, engines, configs).

:class:`Table` wraps one TOML table, remembers its dotted path for error messages, and rejects
keys nobody asked for — a misspelt key is an error that suggests the intended name, never a
silently ignored setting (the failure mode of ``**options`` read with ``.get()``).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

from .errors import InputError


def read_toml(path: str | Path, what: str) -> dict:
    """Parse a TOML file; InputError (one line) when it cannot be read or is not TOML."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: cannot read {what} (not UTF-8 text)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


class Table:
    """A TOML table being read: tracks its path for error messages and the keys consumed."""

    def __init__(self, data: Any, path: str, where: str):
        if not isinstance(data, dict):
            raise InputError(f"{where}: {path or 'file'} must be a table")
        self.data, self.path, self.where = data, path, where
        self.used: set[str] = set()

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, msg: str) -> InputError:
        value = self.data.get(key, None)
        shown = f" = {value!r}" if key in self.data and not isinstance(value, (dict, list)) else ""
        return InputError(f"{self.where}: {self.field(key)}{shown}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ..., kind: str = "a value") -> Any:
        self.used.add(key)
        if key not in self.data:
            typo = self._close_unknown(key)
            if typo is not None:
                raise InputError(f"{self.where}: {self.field(typo)}: unknown key "
                                 f"(did you mean {key!r}?)")
            if default is ...:
                raise InputError(f"{self.where}: {self.field(key)}: missing (expected {kind})")
            return default
        return self.data[key]

    def text(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default, "a string")
        if not isinstance(value, str):
            raise self.fail(key, "must be a string")
        if choices is not None and value not in choices:
            raise self.fail(key, f"must be one of {', '.join(repr(c) for c in choices)}")
        return value

    def number(self, key: str, default: Any = ..., positive: bool = False,
               minimum: float | None = None, maximum: float | None = None) -> float:
        value = self.raw(key, default, "a number")
        return _check_number(self, key, value, positive, minimum, maximum)

    def integer(self, key: str, default: Any = ..., minimum: int = 1, maximum: int | None = None) -> int:
        value = self.raw(key, default, "an integer")
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, "must be an integer")
        if value < minimum:
            raise self.fail(key, f"must be ≥ {minimum}")
        if maximum is not None and value > maximum:
            raise self.fail(key, f"must be ≤ {maximum}")
        return value

    def numbers(self, key: str, count: int, default: Any = ..., positive: bool = False,
                minimum: float | None = None) -> tuple[float, ...]:
        value = self.raw(key, default, f"a list of {count} numbers")
        if not isinstance(value, list) or len(value) != count:
            raise self.fail(key, f"must be a list of {count} numbers")
        return tuple(_check_number(self, key, v, positive, minimum, None) for v in value)

    def table(self, key: str, default: Any = ...) -> "Table":
        value = self.raw(key, default, "a table")
        return Table(value, self.field(key), self.where)

    def tables(self, key: str, default: Any = ...) -> list["Table"]:
        value = self.raw(key, default, "an array of tables")
        if not isinstance(value, list):
            raise self.fail(key, "must be an array of tables ([[" + key + "]])")
        return [Table(v, f"{self.field(key)}[{i}]", self.where) for i, v in enumerate(value)]

    def _close_unknown(self, key: str) -> str | None:
        """An unconsumed key of this table that looks like a misspelling of ``key``."""
        spare = [k for k in self.data if k not in self.used]
        close = difflib.get_close_matches(key, spare, n=1, cutoff=0.8)
        return close[0] if close else None

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            key = unknown[0]
            allowed = ", ".join(sorted(self.used))
            raise InputError(f"{self.where}: {self.field(key)}: unknown key (allowed here: {allowed})")


def _check_number(t: "Table", key: str, value: Any, positive: bool, minimum, maximum) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise t.fail(key, "must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise t.fail(key, "must be a finite number")
    if positive and value <= 0.0:
        raise t.fail(key, "must be > 0")
    if minimum is not None and value < minimum:
        raise t.fail(key, f"must be ≥ {minimum}")
    if maximum is not None and value > maximum:
        raise t.fail(key, f"must be ≤ {maximum}")
    return value

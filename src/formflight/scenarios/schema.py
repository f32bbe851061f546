"""A small declarative schema for scenario files: validation with clear errors, and its own documentation.

Each node validates a value at a dotted path and returns it normalised with
defaults filled. Errors are :class:`formflight.core.errors.ConfigError` naming the key,
the value and what is allowed (with the closest key name for a typo).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import ConfigError, closest
from ..sim.config import MAX_STEPS


class _Required:
    def __repr__(self) -> str:
        return "required"


REQUIRED: Any = _Required()


def _is_num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: The largest integer a key takes: the engine's bound on step counts.
MAX_INTEGER = MAX_STEPS

@dataclass
class Num:
    default: Any = REQUIRED
    doc: str = ""
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    allow_inf: bool = False

    def allowed(self) -> str:
        what = "an integer" if self.integer else "a number"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        s = what + (" " + " and ".join(parts) if parts else "")
        if self.allow_inf:
            s += " (or \"inf\")"
        return s

    def check(self, path: str, v: object) -> Any:
        if self.allow_inf and v in ("inf", "+inf"):
            v = math.inf
        if not _is_num(v) or (self.integer and not isinstance(v, int)):
            raise ConfigError(path, v, self.allowed())
        x = float(v) if not self.integer else int(v)
        if math.isnan(x) or (math.isinf(x) and not self.allow_inf):
            raise ConfigError(path, v, self.allowed())
        if self.integer and abs(x) > MAX_INTEGER:
            raise ConfigError(path, v, f"{self.allowed()}, at most {MAX_INTEGER} in magnitude")
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            raise ConfigError(path, v, self.allowed())
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            raise ConfigError(path, v, self.allowed())
        return x

    def kind(self) -> str:
        return "integer" if self.integer else "number"


@dataclass
class Vec:
    n: int
    default: Any = REQUIRED
    doc: str = ""
    unit: str = ""
    lo: float | None = None
    lo_open: bool = False

    def allowed(self) -> str:
        rng = "" if self.lo is None else f", each {'>' if self.lo_open else '>='} {self.lo:g}"
        return f"a number or a list of {self.n} numbers{rng}"

    def check(self, path: str, v: object) -> Any:
        vals = [v] * self.n if _is_num(v) else v
        if not isinstance(vals, list) or len(vals) != self.n:
            raise ConfigError(path, v, self.allowed())
        out = []
        for i, x in enumerate(vals):
            if not _is_num(x) or not math.isfinite(float(x)):
                raise ConfigError(f"{path}[{i}]", x, "a finite number")
            if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
                raise ConfigError(f"{path}[{i}]", x, f"{'>' if self.lo_open else '>='} {self.lo:g}")
            out.append(float(x))
        return out

    def kind(self) -> str:
        return f"number or list of {self.n}"


def _options(choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None) -> tuple[str, ...] | None:
    """The choices of a node: a tuple, or a function giving them when a file is checked (the law
    names, which registered laws extend)."""
    return choices() if callable(choices) else choices


@dataclass
class Str:
    default: Any = REQUIRED
    doc: str = ""
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None

    def options(self) -> tuple[str, ...] | None:
        """The allowed strings now (None: any string)."""
        return _options(self.choices)

    def allowed(self) -> str:
        options = _options(self.choices)
        return f"one of {list(options)}" if options else "a string"

    def check(self, path: str, v: object) -> Any:
        options = _options(self.choices)
        if not isinstance(v, str) or (options and v not in options):
            hint = closest(v, options) if (isinstance(v, str) and options) else ""
            raise ConfigError(path, v, self.allowed(), hint)
        return v

    def kind(self) -> str:
        return "string"


@dataclass
class Bool:
    default: Any = REQUIRED
    doc: str = ""

    def check(self, path: str, v: object) -> Any:
        if not isinstance(v, bool):
            raise ConfigError(path, v, "true or false")
        return v

    def kind(self) -> str:
        return "boolean"


@dataclass
class StrList:
    default: Any = REQUIRED
    doc: str = ""
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None
    unique: bool = False

    def options(self) -> tuple[str, ...] | None:
        """The allowed strings now (None: any string)."""
        return _options(self.choices)

    def check(self, path: str, v: object) -> Any:
        options = _options(self.choices)
        if not isinstance(v, list):
            raise ConfigError(path, v, f"a list of strings{' from ' + str(list(options)) if options else ''}")
        for i, x in enumerate(v):
            Str(choices=self.choices).check(f"{path}[{i}]", x)
            if self.unique and x in v[:i]:
                raise ConfigError(f"{path}[{i}]", x, f"each entry once ({x!r} is also {path}[{v.index(x)}])")
        return list(v)

    def kind(self) -> str:
        return "list of strings"


@dataclass
class Table:
    fields: dict[str, Any]
    doc: str = ""
    default: Any = field(default_factory=dict)
    #: The node of any key not in ``fields`` (None: such keys are refused); its meaning is the caller's.
    extra: Any = None

    def check(self, path: str, v: object) -> Any:
        if not isinstance(v, dict):
            raise ConfigError(path, v, "a table")
        out: dict[str, Any] = {}
        for k in v:
            if k not in self.fields and self.extra is not None:
                out[k] = self.extra.check(f"{path}.{k}" if path else k, v[k])
            elif k not in self.fields:
                raise ConfigError(f"{path}.{k}" if path else k, v[k], f"a known key: {sorted(self.fields)}",
                                  closest(k, self.fields))
        for k, node in self.fields.items():
            p = f"{path}.{k}" if path else k
            if k in v:
                out[k] = node.check(p, v[k])
            elif node.default is REQUIRED:
                raise ConfigError(p, "missing", f"{_describe(node)} (required)")
            elif isinstance(node, (Table, Kinded)) and isinstance(node.default, dict):
                out[k] = node.check(p, dict(node.default))
            elif node.default is None or isinstance(node, (Either, StrList)):
                out[k] = node.default
            else:
                out[k] = node.check(p, node.default)  # normalise the default (e.g. broadcast a Vec)
        return out

    def kind(self) -> str:
        return "table"


@dataclass
class Raw:
    """A value passed on as it is, checked by whatever builds it (a list of offsets, a template table)."""

    doc: str = ""
    type_name: str = "value"
    default: Any = None

    def check(self, path: str, v: object) -> Any:
        return v

    def kind(self) -> str:
        return self.type_name


@dataclass
class Kinded:
    """A table whose other keys depend on its ``kind``."""

    variants: dict[str, Table]
    doc: str = ""
    default: Any = REQUIRED

    def check(self, path: str, v: object) -> Any:
        if not isinstance(v, dict):
            raise ConfigError(path, v, f"a table with kind = one of {list(self.variants)}")
        kind = v.get("kind", REQUIRED)
        if kind is REQUIRED:
            raise ConfigError(f"{path}.kind", "missing", f"one of {list(self.variants)}")
        if kind not in self.variants:
            raise ConfigError(f"{path}.kind", kind, f"one of {list(self.variants)}", closest(str(kind), self.variants))
        rest = {k: x for k, x in v.items() if k != "kind"}
        out = self.variants[kind].check(path, rest)
        out["kind"] = kind
        return out

    def kind(self) -> str:
        return "table (by kind)"


@dataclass
class Either:
    """A string from ``names`` or a table."""

    names: tuple[str, ...]
    table: Any
    doc: str = ""
    default: Any = REQUIRED

    def check(self, path: str, v: object) -> Any:
        if isinstance(v, str):
            return Str(choices=self.names).check(path, v)
        if isinstance(v, dict):
            return self.table.check(path, v)
        raise ConfigError(path, v, f"one of {list(self.names)} or a table")

    def kind(self) -> str:
        return f"string ({', '.join(self.names)}) or table"


@dataclass
class TableList:
    item: Table
    doc: str = ""
    default: Any = REQUIRED
    min_len: int = 1

    def check(self, path: str, v: object) -> Any:
        if isinstance(v, dict):
            v = [v]
        if not isinstance(v, list) or len(v) < self.min_len:
            raise ConfigError(path, v, f"at least {self.min_len} [[{path}]] table(s)")
        return [self.item.check(f"{path}[{i}]", x) for i, x in enumerate(v)]

    def kind(self) -> str:
        return "array of tables"


def _describe(node: Any) -> str:
    if hasattr(node, "allowed"):
        return node.allowed()
    return node.kind()


def document(node: Any, path: str = "", lines: list[str] | None = None) -> list[str]:
    """Markdown rows ``| key | type | default | allowed / unit | meaning |`` for every key of the schema."""
    lines = [] if lines is None else lines
    if isinstance(node, Table):
        for k, child in node.fields.items():
            p = f"{path}.{k}" if path else k
            _row(lines, p, child)
            if isinstance(child, (Table, Kinded, TableList, Either)):
                document(child, p, lines)
    elif isinstance(node, Kinded):
        for name, t in node.variants.items():
            for k, child in t.fields.items():
                p = f"{path}.{k} (kind = {name})"
                _row(lines, p, child)
                if isinstance(child, (Table, Kinded, Either)):
                    document(child, f"{path}.{k}", lines)
    elif isinstance(node, TableList):
        document(node.item, path, lines)
    elif isinstance(node, Either) and isinstance(node.table, (Table, Kinded)):
        document(node.table, path, lines)
    return lines


def _row(lines: list[str], path: str, node: Any) -> None:
    default = node.default
    if isinstance(default, dict):
        default = "(table)"
    elif default is REQUIRED:
        default = "**required**"
    else:
        default = f"`{default!r}`".replace("|", "\\|")
    allowed = _describe(node) if not isinstance(node, (Table, Kinded, TableList)) else ""
    unit = getattr(node, "unit", "")
    extra = f"{allowed}{'; ' if allowed and unit else ''}{unit}".replace("|", "\\|")
    lines.append(f"| `{path}` | {node.kind()} | {default} | {extra} | {getattr(node, 'doc', '')} |")

"""Declared message schemas: one table per message drives encoding, validation and the fast path.

A schema is a tuple of parts, one per top-level field of the msgpack map, in wire order:

- `Num(key, lo, hi)`: a finite number within [lo, hi] (float32 on the wire for obs/util);
- `Int(key, lo, hi)`: an integer within [lo, hi] (never a bool);
- `AgeMs(key)`: an age in whole milliseconds, 0 .. MAX_AGE_S; seconds on either side;
- `Name(key, nullable)`: a key-space name (teamnet.keys.NAME_PATTERN);
- `RoleName(key)`: one of the role names, or nil;
- `Group(key, fields, nullable)`: a map of the scalar fields above (nil when nullable);
- `Columns(key, fields, max_rows, optional)`: a map of equal-length lists, one per scalar
  field (the unit names travel once per message, not once per row); an optional one is left
  out of the map when it has no rows, and a map without it has none;
- `RoleScores(key, lo, hi)`: {role name: number};
- `JsonMap(key)`: a map of JSON-like values (strings as keys, finite floats, bounded depth).

From the same table: `encode_body` checks values and builds the map; `decode_checked` walks
the map and names the first thing wrong (a MessageError with the DropReason); `compile_fast`
generates one straight-line function that accepts exactly what `decode_checked` accepts and
returns the same values (or None, and the checked walk then names the error). The values
are plain tuples in the table's order: a Group is a tuple of its fields (or None), Columns a
tuple of row tuples, an age is seconds. The mapping to records lives with the messages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from teamnet.errors import DropReason, MessageError
from teamnet.keys import NAME_PATTERN, check_name

MAX_AGE_S: Final = 60.0
MAX_AGE_MS: Final = int(MAX_AGE_S * 1000)
# The status snapshot is nested JSON-like data; this bounds the recursion of its check.
MAX_JSON_DEPTH: Final = 8


@dataclass(frozen=True, slots=True)
class Num:
    key: str
    lo: float
    hi: float
    doc: str = ""


@dataclass(frozen=True, slots=True)
class Int:
    key: str
    lo: int
    hi: int
    doc: str = ""


@dataclass(frozen=True, slots=True)
class AgeMs:
    key: str
    doc: str = "age relative to `t_ms`, ms"


@dataclass(frozen=True, slots=True)
class Name:
    key: str
    nullable: bool = False
    doc: str = ""


@dataclass(frozen=True, slots=True)
class RoleName:
    key: str
    doc: str = ""


Scalar = Num | Int | AgeMs | Name | RoleName


@dataclass(frozen=True, slots=True)
class Group:
    key: str
    fields: tuple[Scalar, ...]
    nullable: bool = False
    doc: str = ""


@dataclass(frozen=True, slots=True)
class Columns:
    key: str
    fields: tuple[Scalar, ...]
    max_rows: int
    doc: str = ""
    optional: bool = False  # absent when empty (added fields keep older messages' bytes)

    def empty_map(self) -> dict[str, list[Any]]:
        """What an absent optional part reads as: no rows."""
        return {f.key: [] for f in self.fields}


@dataclass(frozen=True, slots=True)
class RoleScores:
    key: str
    lo: float
    hi: float
    doc: str = ""


@dataclass(frozen=True, slots=True)
class JsonMap:
    key: str
    doc: str = ""


Part = Scalar | Group | Columns | RoleScores | JsonMap


@dataclass(frozen=True, slots=True)
class Schema:
    kind: str
    parts: tuple[Part, ...]
    single_float: bool  # floats as float32 on the wire (half the bytes, 1e-6 m at 10 m)


# ---------------------------------------------------------------------------------------------
# Encoding: values (in table order) -> the map's entries


def _bad(detail: str) -> MessageError:
    return MessageError(DropReason.BAD_VALUE, detail)


def _finite(value: float, what: str, lo: float, hi: float) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise _bad(f"{what}={value!r} not in [{lo}, {hi}]")
    return float(value)


def ms(seconds: float) -> int:
    return int(round(seconds * 1000.0))


def _encode_scalar(f: Scalar, value: Any, where: str, roles: frozenset[str]) -> Any:
    what = f"{where}{f.key}"
    if isinstance(f, Num):
        return _finite(value, what, f.lo, f.hi)
    if isinstance(f, Int):
        if isinstance(value, bool) or not isinstance(value, int) or not f.lo <= value <= f.hi:
            raise _bad(f"{what}={value!r} not in [{f.lo}, {f.hi}]")
        return value
    if isinstance(f, AgeMs):
        # Data stamped a little after t (same cycle, rounding to ms) counts as age 0.
        return ms(_finite(max(0.0, value), what, 0.0, MAX_AGE_S))
    if isinstance(f, Name):
        if value is None and f.nullable:
            return None
        return check_name(value, what)
    if value is not None and value not in roles:
        raise _bad(f"role {value!r} is not one of {sorted(roles)}")
    return value


def encode_body(
    parts: Sequence[Part], values: Sequence[Any], roles: frozenset[str]
) -> dict[str, Any]:
    """The map entries of `values` (one per part); raises MessageError for a value that
    cannot go on the wire (not finite, out of range, a bad name or role)."""
    out: dict[str, Any] = {}
    for part, value in zip(parts, values, strict=True):
        key = part.key
        if isinstance(part, Group):
            if value is None and part.nullable:
                out[key] = None
            else:
                w = f"{key}."
                out[key] = {
                    f.key: _encode_scalar(f, v, w, roles)
                    for f, v in zip(part.fields, value, strict=True)
                }
        elif isinstance(part, Columns):
            rows = tuple(value)
            if len(rows) > part.max_rows:
                raise _bad(f"{len(rows)} {key} > {part.max_rows}")
            if part.optional and not rows:
                continue
            w = f"{key}."
            out[key] = {
                f.key: [_encode_scalar(f, row[i], w, roles) for row in rows]
                for i, f in enumerate(part.fields)
            }
        elif isinstance(part, RoleScores):
            for role in value:
                if role not in roles:
                    raise _bad(f"role {role!r} is not one of {sorted(roles)}")
            out[key] = {r: _finite(x, f"{key}.{r}", part.lo, part.hi) for r, x in value.items()}
        elif isinstance(part, JsonMap):
            check_json_like(value, key, 0)
            out[key] = dict(value)
        else:
            out[key] = _encode_scalar(part, value, "", roles)
    return out


# ---------------------------------------------------------------------------------------------
# The checked decoder: slower, and names what is wrong


def get(m: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in m:
        raise MessageError(DropReason.MISSING, f"{where}{key}")
    return m[key]


def as_map(v: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise MessageError(DropReason.BAD_TYPE, f"{where} must be a map")
    return v


def check_int(v: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise MessageError(DropReason.BAD_TYPE, f"{what} must be an integer")
    if not lo <= v <= hi:
        raise _bad(f"{what}={v} not in [{lo}, {hi}]")
    return v


def check_name_value(v: Any, what: str) -> str:
    if not isinstance(v, str):
        raise MessageError(DropReason.BAD_TYPE, f"{what} must be a string")
    try:
        return check_name(v, what)
    except ValueError as e:
        raise _bad(str(e)) from None


def _check_num(v: Any, what: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MessageError(DropReason.BAD_TYPE, f"{what} must be a number")
    return _finite(float(v), what, lo, hi)


def _check_role(v: Any, what: str, roles: frozenset[str]) -> str | None:
    if v is None:
        return None
    if not isinstance(v, str):
        raise MessageError(DropReason.BAD_TYPE, f"{what} must be a string or nil")
    if v not in roles:
        raise _bad(f"{what}={v!r} is not one of {sorted(roles)}")
    return v


def _decode_scalar(f: Scalar, v: Any, what: str, roles: frozenset[str]) -> Any:
    if isinstance(f, Num):
        return _check_num(v, what, f.lo, f.hi)
    if isinstance(f, Int):
        return check_int(v, what, f.lo, f.hi)
    if isinstance(f, AgeMs):
        return check_int(v, what, 0, MAX_AGE_MS) / 1000.0
    if isinstance(f, Name):
        return None if v is None and f.nullable else check_name_value(v, what)
    return _check_role(v, what, roles)


def _json_like(v: Any, depth: int) -> bool:
    """Whether check_json_like passes, without naming anything (the path strings cost most
    of the walk over a daemon's status, once a second per robot)."""
    if depth > MAX_JSON_DEPTH:
        return False
    if isinstance(v, Mapping):
        return all(isinstance(k, str) and _json_like(x, depth + 1) for k, x in v.items())
    if isinstance(v, list | tuple):
        return all(_json_like(x, depth + 1) for x in v)
    if isinstance(v, float):
        return math.isfinite(v)
    return v is None or isinstance(v, bool | int | str)


def check_json_like(v: Any, where: str, depth: int) -> None:
    if not _json_like(v, depth):
        _name_what_is_not_json_like(v, where, depth)


def _name_what_is_not_json_like(v: Any, where: str, depth: int) -> None:
    if depth > MAX_JSON_DEPTH:
        raise _bad(f"{where} nests deeper than {MAX_JSON_DEPTH}")
    if isinstance(v, Mapping):
        for k, x in v.items():
            if not isinstance(k, str):
                raise MessageError(DropReason.BAD_TYPE, f"{where} has a non-string key")
            _name_what_is_not_json_like(x, f"{where}.{k}", depth + 1)
    elif isinstance(v, list | tuple):
        for i, x in enumerate(v):
            _name_what_is_not_json_like(x, f"{where}[{i}]", depth + 1)
    elif isinstance(v, float):
        if not math.isfinite(v):
            raise _bad(f"{where} is not finite")
    elif not (v is None or isinstance(v, bool | int | str)):
        raise MessageError(DropReason.BAD_TYPE, f"{where} is a {type(v).__name__}")


def _decode_part(part: Part, m: Mapping[str, Any], roles: frozenset[str]) -> Any:
    key = part.key
    if isinstance(part, Columns) and part.optional and key not in m:
        v: Any = part.empty_map()
    else:
        v = get(m, key, "")
    if isinstance(part, Group):
        if v is None and part.nullable:
            return None
        g = as_map(v, key)
        return tuple(
            _decode_scalar(f, get(g, f.key, f"{key}."), f"{key}.{f.key}", roles)
            for f in part.fields
        )
    if isinstance(part, Columns):
        o = as_map(v, key)
        cols = [get(o, f.key, f"{key}.") for f in part.fields]
        for f, col in zip(part.fields, cols, strict=True):
            if not isinstance(col, list):
                raise MessageError(DropReason.BAD_TYPE, f"{key}.{f.key} must be a list")
        n = len(cols[0])
        if n > part.max_rows or any(len(col) != n for col in cols):
            raise _bad(f"{key} columns differ in length or are longer than {part.max_rows}")
        return tuple(
            tuple(
                _decode_scalar(f, col[i], f"{key}[{i}].{f.key}", roles)
                for f, col in zip(part.fields, cols, strict=True)
            )
            for i in range(n)
        )
    if isinstance(part, RoleScores):
        scores: dict[str, float] = {}
        for r, x in as_map(v, key).items():
            if not isinstance(r, str):
                raise MessageError(DropReason.BAD_TYPE, f"{key} has a non-string key")
            _check_role(r, key, roles)
            scores[r] = _check_num(x, f"{key}.{r}", part.lo, part.hi)
        return scores
    if isinstance(part, JsonMap):
        check_json_like(as_map(v, key), key, 0)
        return v
    return _decode_scalar(part, v, key, roles)


def decode_checked(
    parts: Sequence[Part], m: Mapping[str, Any], roles: frozenset[str]
) -> tuple[Any, ...]:
    """The values of `parts` in `m`; raises MessageError naming the first thing wrong."""
    return tuple(_decode_part(p, m, roles) for p in parts)


# ---------------------------------------------------------------------------------------------
# The fast path, generated from the table: the same checks inlined, no error naming


class _Source:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.names = 0

    def name(self) -> str:
        self.names += 1
        return f"_{self.names}"

    def add(self, indent: int, line: str) -> None:
        self.lines.append("    " * indent + line)


def _scalar_test(f: Scalar, x: str) -> tuple[str, str]:
    """(the condition that `x` is valid, the expression of its decoded value)."""
    if isinstance(f, Num):
        return f"type({x}) in NUM and {f.lo!r} <= {x} <= {f.hi!r}", f"float({x})"
    if isinstance(f, Int):
        return f"type({x}) is int and {f.lo!r} <= {x} <= {f.hi!r}", x
    if isinstance(f, AgeMs):
        return f"type({x}) is int and 0 <= {x} <= {MAX_AGE_MS}", f"{x} / 1000.0"
    if isinstance(f, Name):
        ok = f"(type({x}) is str and NAME_OK({x}) is not None)"
        return (f"({x} is None or {ok})" if f.nullable else ok), x
    return f"({x} is None or (type({x}) is str and {x} in ROLES))", x


def _emit_scalars(src: _Source, indent: int, fields: Sequence[Scalar], m: str) -> list[str]:
    """Reads `fields` from the map `m`, returns on any invalid one; the value expressions."""
    names = [src.name() for _ in fields]
    for n, f in zip(names, fields, strict=True):
        src.add(indent, f"{n} = {m}[{f.key!r}]")
    tests, values = zip(
        *(_scalar_test(f, n) for n, f in zip(names, fields, strict=True)), strict=True
    )
    src.add(indent, f"if not ({' and '.join(tests)}):")
    src.add(indent + 1, "return None")
    return list(values)


def _emit_part(src: _Source, part: Part, m: str) -> str | None:
    """Code that checks one part; the name holding its value (None: not compilable)."""
    out = src.name()
    v = src.name()
    if isinstance(part, Columns) and part.optional:
        src.add(1, f"{v} = {m}.get({part.key!r}, {part.empty_map()!r})")
    else:
        src.add(1, f"{v} = {m}[{part.key!r}]")
    if isinstance(part, Group):
        indent = 1
        if part.nullable:
            src.add(1, f"if {v} is None:")
            src.add(2, f"{out} = None")
            src.add(1, "else:")
            indent = 2
        src.add(indent, f"if type({v}) is not dict:")
        src.add(indent + 1, "return None")
        values = _emit_scalars(src, indent, part.fields, v)
        src.add(indent, f"{out} = ({', '.join(values)},)")
        return out
    if isinstance(part, Columns):
        src.add(1, f"if type({v}) is not dict:")
        src.add(2, "return None")
        cols = [src.name() for _ in part.fields]
        for c, f in zip(cols, part.fields, strict=True):
            src.add(1, f"{c} = {v}[{f.key!r}]")
        typed = " or ".join(f"type({c}) is not list" for c in cols)
        src.add(1, f"if {typed}:")
        src.add(2, "return None")
        n = src.name()
        src.add(1, f"{n} = len({cols[0]})")
        same = " or ".join(f"len({c}) != {n}" for c in cols[1:])
        src.add(1, f"if {n} > {part.max_rows} {'or ' + same if same else ''}:")
        src.add(2, "return None")
        src.add(1, f"{out} = []")
        cells = [src.name() for _ in part.fields]
        src.add(1, f"for {', '.join(cells)} in zip({', '.join(cols)}):")
        row_tests, row_values = zip(
            *(_scalar_test(f, c) for c, f in zip(cells, part.fields, strict=True)), strict=True
        )
        src.add(2, f"if not ({' and '.join(row_tests)}):")
        src.add(3, "return None")
        src.add(2, f"{out}.append(({', '.join(row_values)},))")
        src.add(1, f"{out} = tuple({out})")
        return out
    if isinstance(part, RoleScores):
        src.add(1, f"if type({v}) is not dict:")
        src.add(2, "return None")
        src.add(1, f"{out} = {{}}")
        r, x = src.name(), src.name()
        src.add(1, f"for {r}, {x} in {v}.items():")
        cond = (
            f"type({r}) is str and {r} in ROLES and type({x}) in NUM"
            f" and {part.lo!r} <= {x} <= {part.hi!r}"
        )
        src.add(2, f"if not ({cond}):")
        src.add(3, "return None")
        src.add(2, f"{out}[{r}] = float({x})")
        return out
    if isinstance(part, JsonMap):
        return None
    test, value = _scalar_test(part, v)
    src.add(1, f"if not ({test}):")
    src.add(2, "return None")
    src.add(1, f"{out} = {value}")
    return out


FastDecoder = Callable[[dict[Any, Any]], tuple[Any, ...] | None]


def compile_fast(parts: Sequence[Part], roles: frozenset[str]) -> FastDecoder | None:
    """One function that returns the values of `parts` in a map exactly when
    `decode_checked` would (and the same values), else None; None if a part (JsonMap)
    has no fast path."""
    body = _Source()
    outs = []
    for part in parts:
        out = _emit_part(body, part, "m")
        if out is None:
            return None
        outs.append(out)
    body.add(1, f"return ({', '.join(outs)},)")
    fast: FastDecoder = _define("m", body, roles, "decoder")
    return fast


def _define(arg: str, body: _Source, roles: frozenset[str], what: str) -> Any:
    """The generated function `fast(arg)` around `body`: a missing key, a wrong arity, or
    an unhashable value looked up in a set give None (the checked walk then names it)."""
    # The helpers are default arguments: locals, faster than globals in the hot path.
    lines = [f"def fast({arg}, NUM=NUM, ROLES=ROLES, NAME_OK=NAME_OK):", "    try:"]
    lines += ["    " + line for line in body.lines]
    lines += ["    except (KeyError, TypeError, ValueError):", "        return None"]
    scope: dict[str, Any] = {"NUM": (float, int), "ROLES": roles,
                             "NAME_OK": NAME_PATTERN.fullmatch}  # fmt: skip
    code = compile("\n".join(lines), f"<teamnet fast {what}>", "exec")
    exec(code, scope)  # noqa: S102 - our own source, generated from the declared tables
    return scope["fast"]


def _encode_test(f: Scalar, x: str) -> tuple[str, str]:
    """(the condition that the value `x` can go on the wire, the wire value)."""
    if isinstance(f, AgeMs):
        # As encode_body: an age below 0 (stamped a little after t) counts as 0.
        clamped = f"({x} if {x} > 0.0 else 0.0)"
        return (f"type({x}) in NUM and {clamped} <= {MAX_AGE_S!r}",
                f"int(round({clamped} * 1000.0))")  # fmt: skip
    test, _ = _scalar_test(f, x)
    return test, (f"float({x})" if isinstance(f, Num) else x)


def _emit_encode_part(src: _Source, part: Part, value: str) -> str | None:
    """Code that checks one part's value and builds its wire form; the name holding it."""
    out = src.name()
    if isinstance(part, Group | Columns):
        names = [src.name() for _ in part.fields]
        tests, wire = zip(
            *(_encode_test(f, n) for f, n in zip(part.fields, names, strict=True)), strict=True
        )
        keys = [f.key for f in part.fields]
        if isinstance(part, Group):
            indent = 1
            if part.nullable:
                src.add(1, f"if {value} is None:")
                src.add(2, f"{out} = None")
                src.add(1, "else:")
                indent = 2
            src.add(indent, f"{', '.join(names)}, = {value}")
            src.add(indent, f"if not ({' and '.join(tests)}):")
            src.add(indent + 1, "return None")
            pairs = ", ".join(f"{k!r}: {w}" for k, w in zip(keys, wire, strict=True))
            src.add(indent, f"{out} = {{{pairs}}}")
            return out
        cols = [src.name() for _ in part.fields]
        src.add(1, f"if len({value}) > {part.max_rows}:")
        src.add(2, "return None")
        for c in cols:
            src.add(1, f"{c} = []")
        src.add(1, f"for {', '.join(names)}, in {value}:")
        src.add(2, f"if not ({' and '.join(tests)}):")
        src.add(3, "return None")
        for c, w in zip(cols, wire, strict=True):
            src.add(2, f"{c}.append({w})")
        pairs = ", ".join(f"{k!r}: {c}" for k, c in zip(keys, cols, strict=True))
        src.add(1, f"{out} = {{{pairs}}}")
        return out
    if isinstance(part, RoleScores):
        r, x = src.name(), src.name()
        src.add(1, f"{out} = {{}}")
        src.add(1, f"for {r}, {x} in {value}.items():")
        cond = f"{r} in ROLES and type({x}) in NUM and {part.lo!r} <= {x} <= {part.hi!r}"
        src.add(2, f"if not ({cond}):")
        src.add(3, "return None")
        src.add(2, f"{out}[{r}] = float({x})")
        return out
    if isinstance(part, JsonMap):
        return None
    test, wire_value = _encode_test(part, value)
    src.add(1, f"if not ({test}):")
    src.add(2, "return None")
    src.add(1, f"{out} = {wire_value}")
    return out


FastEncoder = Callable[[Sequence[Any]], dict[str, Any] | None]


def compile_encoder(parts: Sequence[Part], roles: frozenset[str]) -> FastEncoder | None:
    """One function that builds the map `encode_body` would from values that can go on the
    wire, and None for anything else (`encode_body` then names what is wrong); None if a
    part (JsonMap) has no fast path."""
    body = _Source()
    values = [body.name() for _ in parts]
    body.add(1, f"{', '.join(values)}, = v")
    outs = []
    for part, value in zip(parts, values, strict=True):
        out = _emit_encode_part(body, part, value)
        if out is None:
            return None
        outs.append(out)
    pairs = ", ".join(f"{p.key!r}: {o}" for p, o in zip(parts, outs, strict=True))
    body.add(1, f"out = {{{pairs}}}")
    for part, value in zip(parts, values, strict=True):
        if isinstance(part, Columns) and part.optional:
            body.add(1, f"if not {value}:")
            body.add(2, f"del out[{part.key!r}]")
    body.add(1, "return out")
    fast: FastEncoder = _define("v", body, roles, "encoder")
    return fast


# ---------------------------------------------------------------------------------------------
# The table as documentation


def _scalar_doc(f: Scalar) -> tuple[str, str]:
    if isinstance(f, Num):
        return "float", f"[{f.lo:g}, {f.hi:g}]"
    if isinstance(f, Int):
        return "int", f"[{f.lo}, {f.hi}]"
    if isinstance(f, AgeMs):
        return "int (ms)", f"[0, {MAX_AGE_MS}]"
    if isinstance(f, Name):
        return "name" + (" or nil" if f.nullable else ""), "key-space name"
    return "role or nil", "a role name"


def table_rows(schema: Schema) -> list[tuple[str, str, str, str]]:
    """(field path, type, range, meaning) for every field of `schema` (for docs/teamnet.md)."""
    rows: list[tuple[str, str, str, str]] = []
    for part in schema.parts:
        if isinstance(part, Group | Columns):
            kind = "map" + (" or nil" if isinstance(part, Group) and part.nullable else "")
            if isinstance(part, Columns):
                absent = ", absent when empty" if part.optional else ""
                kind = f"columns (<= {part.max_rows} rows{absent})"
            rows.append((part.key, kind, "", part.doc))
            for f in part.fields:
                t, r = _scalar_doc(f)
                rows.append((f"{part.key}.{f.key}", t, r, f.doc))
        elif isinstance(part, RoleScores):
            rows.append((part.key, "{role: float}", f"[{part.lo:g}, {part.hi:g}]", part.doc))
        elif isinstance(part, JsonMap):
            rows.append((part.key, "map (JSON-like)", f"depth <= {MAX_JSON_DEPTH}", part.doc))
        else:
            t, r = _scalar_doc(part)
            rows.append((part.key, t, r, part.doc))
    return rows

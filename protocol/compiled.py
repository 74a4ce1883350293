"""The codec's fast path: one decoder and one encoder per message type, generated once.

`protocol.codec` keeps the reference decoder (a tree of small per-type closures that names the
reason and field of every refusal). Walking that tree costs ~10 µs per RobotState, against
~1.5 µs for `msgpack.unpackb` of the same bytes, and every message of the robot streams takes it,
100 Hz per robot. This module writes, from each dataclass's annotations, one flat Python
function per type, compiled once (as `dataclasses` writes `__init__`): every field is read by
name, its type checked with `type(x) is T`, floats checked finite, nested maps decoded inline
(no call per nested map), and each instance built without calling `__init__` (below). Then each
type's own `__post_init__` runs: the value rules stay in the message classes, in one place.
`source()` returns the generated text, for reading.

A fast decoder only says yes or "not me": on any doubt (a missing key, another type, a value
rule, a key that is not a string) it raises, and the codec asks the reference decoder, which
accepts or refuses with the exact reason and field. So the reasons and counts of refusals are
the reference's by construction, and the fast path is right when it accepts exactly what the
reference accepts, with equal results: `tests/protocol/test_codec_fast.py` checks both on
generated, corrupted and truncated messages.

Building without `__init__`: each decoder fills a plain slotted twin of the class and then
sets its `__class__` (protocol.build, which also gives producers `constructor(cls)`): an
ordinary frozen instance, at a fraction of `__init__`'s cost.

Arrays: a type with a `tuple[...]` field anywhere is unpacked with `use_list=False`, so that the
field arrives as the tuple the dataclass holds, and is checked, not copied; a type without one
is unpacked with lists (nothing it accepts is one). Otherwise a gated decoder calls `unpackb`
with msgpack's defaults, because each keyword argument costs the call ~40 ns (~2 % of a
RobotState's decode): the default `strict_map_key` makes a key that is not a str or bytes raise,
"not me" like any doubt, and the decoders still check that every key is a str.

A new optional field (a default, `X | None`, a nested dataclass or enum) needs nothing here: the
functions are written from the annotations when `protocol.codec` is imported.

This module does not know Zenoh, the payload limits, protocol versions or rejection reasons.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgpack

from protocol.build import default_of, twin_of
from protocol.ids import VALID_NAMES, str_name_problem
from protocol.messages import _checks as checks


class NotFast(Exception):
    """The fast decoder cannot accept this input; the reference decoder decides why."""


_Fn = Callable[..., Any]
_SMALL_INTS = (-5, 256)  # the ints CPython keeps one object of
_GATED = "g_"  # the locals' tag of a top-level map that passed a Gate


class _Writer:
    """Source text and namespace of the generated functions, one per dataclass and array type."""

    def __init__(self) -> None:
        self.namespace: dict[str, object] = {
            "NotFast": NotFast,
            "_float": float,
            "_int": int,
            "_str": str,
            "_bool": bool,
            "_tuple": tuple,
            "_dict": dict,
            "_none": type(None),
            "_keys_are_str": _keys_are_str,
            "_name_problem": str_name_problem,
            "_valid_names": VALID_NAMES,
            "_unpackb": msgpack.unpackb,
        }
        self.names: dict[object, str] = {}
        self.chunks: list[str] = []
        self.source: list[str] = []  # everything compiled so far, for reading (`source()`)
        self._counter = 0

    def constant(self, value: object, stem: str) -> str:
        self._counter += 1
        name = f"_{stem}{self._counter}"
        self.namespace[name] = value
        return name

    def literal(self, value: object, stem: str) -> str:
        """A finite int or float as its literal (a constant the function holds, not a global
        to look up: `repr` of a float reads back as the same float), anything else by name."""
        if type(value) is int or (type(value) is float and math.isfinite(value)):
            return f"({value!r})"
        return self.constant(value, stem)

    # ---- decoding ------------------------------------------------------------------------

    def check(
        self, hint: object, var: str, indent: str, rule: checks.Rule | None = None
    ) -> list[str]:
        """Lines that check (and convert, for int -> float) the value in local `var`, and that
        it keeps its field's value `rule`, if any."""
        args = typing.get_args(hint)
        if rule is not None and isinstance(hint, types.UnionType):  # `X | None`, `optional` rule
            inner = next(a for a in args if a is not type(None))
            if len(args) != 2 or type(None) not in args or not rule.optional:
                raise TypeError(f"rule {rule!r} on a field of type {hint!r}")  # pragma: no cover
            inside = self.check(inner, var, indent + "    ", rule)
            return [f"{indent}if {var} is not None:", *inside]
        if rule is not None:
            if hint not in (float, int, str):  # pragma: no cover - a declaration mistake
                raise TypeError(f"rule {rule!r} on a field of type {hint!r}")
            lines = self.check(hint, var, indent)
            if hint is float:
                lines.pop()  # the finiteness test: the rule's own comparisons decide it
            if isinstance(rule, checks.Name):  # the type is checked: the name itself
                return [
                    *lines,
                    f"{indent}if {var} not in _valid_names and _name_problem({var}) is not None:",
                    f"{indent}    raise NotFast",
                ]
            test = checks.passes(rule, var, lambda value: self.literal(value, "bound"))
            if hint is int:  # one test for the type and the range
                return [f"{indent}if type({var}) is not _int or not {test}: raise NotFast"]
            return [*lines, f"{indent}if not {test}: raise NotFast"]
        if hint is bool:
            return [f"{indent}if type({var}) is not _bool: raise NotFast"]
        if hint is int:
            return [f"{indent}if type({var}) is not _int: raise NotFast"]
        if hint is str:
            return [f"{indent}if type({var}) is not _str: raise NotFast"]
        if hint is float:
            # Integers are accepted for floats (as in the reference); `x - x` is 0.0 only for
            # finite x (inf - inf and nan - nan are nan).
            return [
                f"{indent}if type({var}) is not _float:",
                f"{indent}    if type({var}) is not _int: raise NotFast",
                f"{indent}    {var} = _float({var})",
                f"{indent}if {var} - {var} != 0.0: raise NotFast",
            ]
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            members = self.constant({m.value: m for m in hint}, "members")
            return [
                f"{indent}if type({var}) is not _str: raise NotFast",
                f"{indent}{var} = {members}[{var}]",
            ]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            return self.build(hint, var, var, indent, f"{var}_")
        if isinstance(hint, types.UnionType) and len(args) == 2 and type(None) in args:
            inner = next(a for a in args if a is not type(None))
            return [f"{indent}if {var} is not None:", *self.check(inner, var, indent + "    ")]
        if typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis:
            return [f"{indent}{var} = {self.array(args[0])}({var})"]
        raise TypeError(f"codec cannot handle the annotation {hint!r}")  # pragma: no cover

    def array(self, item: object) -> str:
        key = ("array", item)
        if key in self.names:
            return self.names[key]
        name = self.names[key] = f"_array{len(self.names)}"
        lines = [f"def {name}(a):", "    if type(a) is not _tuple: raise NotFast"]
        body = self.check(item, "x", "        ")
        if item in (bool, int, str):  # checked in place: the tuple is the value
            lines += ["    for x in a:", *body, "    return a"]
        else:
            lines += ["    out = []", "    for x in a:", *body, "        out.append(x)"]
            lines += ["    return _tuple(out)"]
        self.chunks.append("\n".join(lines))
        return name

    def decoder(
        self,
        cls: type[Any],
        head: tuple[tuple[str, object], ...],
        gate: Gate | None,
        refer: Refer | None = None,
    ) -> str:
        key = ("decode", cls, head, gate, refer)
        if key in self.names:
            return self.names[key]
        name = self.names[key] = f"_decode{len(self.names)}_{cls.__name__}"
        if gate is None:
            lines, indent = [f"def {name}(m):"], "    "
        else:  # from the bytes: the gate, then msgpack, in the same function
            test = f"len(data) > {self.literal(gate.max_bytes, 'limit')}"
            if gate.first is not None:
                test += f" or data[0] not in {self.constant(gate.first, 'first')}"
            unpack = "_unpackb(data, use_list=False)" if _has_array(cls) else "_unpackb(data)"
            if refer is None:
                lines, indent = [f"def {name}(data):"], "    "
            else:  # the whole decode in one call: "not me" goes to the referee, in here
                lines, indent = [f"def {name}(data, known=None):", "    try:"], "        "
            lines += [f"{indent}if {test}: raise NotFast", f"{indent}m = {unpack}"]
        lines += [*self.build(cls, "m", "o", indent, "" if gate is None else _GATED, head)]
        if refer is not None:
            lines += [
                "    except Exception:",
                f"        o = {self.constant(refer.decide, 'decide')}(data)",
            ]
            if refer.check is not None:
                lines.append(
                    f"    if known is not None: {self.constant(refer.check, 'check')}(o, known)"
                )
        lines.append("    return o")
        self.chunks.append("\n".join(lines))
        return name

    def build(
        self,
        cls: type[Any],
        src: str,
        out: str,
        indent: str,
        tag: str,
        head: tuple[tuple[str, object], ...] = (),
    ) -> list[str]:
        """Lines that decode the map in local `src` into an instance of `cls` in local `out`.

        Nested dataclasses are written inline (no call per nested map); `tag` keeps their
        locals apart. `head` are keys the map must also hold with exactly these values."""
        hints = typing.get_type_hints(cls)
        fields = dataclasses.fields(cls)
        rules = _rules_of(cls)
        seen = f"{tag}seen"
        required = sum(1 for f in fields if default_of(f) is dataclasses.MISSING) + len(head)
        # Any value msgpack makes but a map (array, str, bytes, number, nil, ext, timestamp)
        # fails the first subscript with a str below (TypeError), which is "not me" like any
        # other exception; a gated payload's first is its envelope's. Only a map of optional
        # fields alone, read with `.get`, needs the test.
        lines = (
            [f"{indent}if type({src}) is not _dict: raise NotFast"]
            if tag != _GATED and required == 0
            else []
        )
        for k, value in head:  # the envelope: exact type and value
            want = self.constant(value, "head")
            if type(value) is str:  # only a str equals a str
                lines.append(f"{indent}if {src}[{k!r}] != {want}: raise NotFast")
            elif type(value) is int and _SMALL_INTS[0] <= value <= _SMALL_INTS[1]:
                # CPython keeps one object per small int, and msgpack's come from it: identity
                # is type and value at once. Another object (another interpreter) is "not me".
                lines.append(f"{indent}if {src}[{k!r}] is not {want}: raise NotFast")
            else:  # 1 == True == 1.0: the type too
                want_type = self.constant(type(value), "type")
                lines.append(f"{indent}h = {src}[{k!r}]")
                lines.append(f"{indent}if type(h) is not {want_type} or h != {want}: raise NotFast")
        optional = required < len(fields) + len(head)
        if optional:  # counted as they are found; else every key is known in advance
            lines.append(f"{indent}{seen} = {required}")
        else:
            seen = str(required)
        names = [f"{tag}f{i}" for i in range(len(fields))]
        for f, var in zip(fields, names, strict=True):
            default = default_of(f)
            if default is dataclasses.MISSING:  # KeyError when missing: ask the reference
                lines.append(f"{indent}{var} = {src}[{f.name!r}]")
                lines += self.check(hints[f.name], var, indent, rules.get(f.name))
            else:
                absent = self.constant(object(), "absent")
                lines += [
                    f"{indent}{var} = {src}.get({f.name!r}, {absent})",
                    f"{indent}if {var} is {absent}:",
                    f"{indent}    {var} = {self.constant(default, 'default')}",
                    f"{indent}else:",
                    f"{indent}    {seen} += 1",
                    *self.check(hints[f.name], var, indent + "    ", rules.get(f.name)),
                ]
        # Keys other than the fields are ignored (forward compatibility), but must be strings
        # like every key; when every key is a field's, no scan is needed.
        lines.append(f"{indent}if len({src}) != {seen} and not _keys_are_str({src}): raise NotFast")
        lines.append(f"{indent}{out} = {self.constant(twin_of(cls), 'twin')}()")
        lines += [f"{indent}{out}.{f.name} = {var}" for f, var in zip(fields, names, strict=True)]
        lines.append(f"{indent}{out}.__class__ = {self.constant(cls, 'cls')}")
        post_init = getattr(cls, "__post_init__", None)
        if post_init is not None and not rules:  # rules as data were tested inline above
            lines.append(f"{indent}{self.constant(post_init, 'post_init')}({out})")
        return lines

    # ---- encoding ------------------------------------------------------------------------

    def plain(self, hint: object, expr: str) -> str:
        """An expression turning `expr` (of type `hint`) into plain msgpack-able values."""
        args = typing.get_args(hint)
        if hint in (bool, int, float, str):
            return expr
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            return f"{expr}.value"
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            return f"{self.encoder(hint)}({expr})"
        if isinstance(hint, types.UnionType) and len(args) == 2 and type(None) in args:
            inner = next(a for a in args if a is not type(None))
            inner_expr = self.plain(inner, "x")
            if inner_expr == "x":
                return expr
            return f"(None if (x := {expr}) is None else {inner_expr})"
        if typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis:
            item = self.plain(args[0], "y")
            return expr if item == "y" else f"[{item} for y in {expr}]"
        raise TypeError(f"codec cannot handle the annotation {hint!r}")  # pragma: no cover

    def encoder(self, cls: type[Any], head: tuple[tuple[str, object], ...] = ()) -> str:
        key = ("encode", cls, head)
        if key in self.names:
            return self.names[key]
        name = self.names[key] = f"_encode{len(self.names)}_{cls.__name__}"
        hints = typing.get_type_hints(cls)
        items = [f"{k!r}: {self.constant(v, 'head')}" for k, v in head]
        items += [
            f"{f.name!r}: {self.plain(hints[f.name], 'o.' + f.name)}"
            for f in dataclasses.fields(cls)
        ]
        self.chunks.append(f"def {name}(o):\n    return {{{', '.join(items)}}}")
        return name

    def compile(self) -> None:
        text = "\n\n".join(self.chunks)
        exec(text, self.namespace)  # our own source, written above from the annotations
        self.source.append(text)
        self.chunks = []


def _rules_of(cls: type[Any]) -> dict[str, checks.Rule]:
    """The value rules `cls` declares as data (`RULES`), by field. A class that declares them
    validates nothing else (its `__post_init__` is `_checks.validator(RULES)`), so a decoder
    that tests them inline need not call it."""
    declared: tuple[checks.Rule, ...] = cls.__dict__.get("RULES", ())
    by_field = {rule.field: rule for rule in declared}
    if len(by_field) != len(declared):  # pragma: no cover - a declaration mistake
        raise TypeError(f"{cls.__name__}.RULES: one rule per field")
    return by_field


def _has_array(hint: object) -> bool:
    """Whether a value of type `hint` can hold a `tuple[...]`, at any depth."""
    if typing.get_origin(hint) is tuple:
        return True
    if isinstance(hint, types.UnionType):
        return any(_has_array(arg) for arg in typing.get_args(hint))
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        hints = typing.get_type_hints(hint)
        return any(_has_array(hints[f.name]) for f in dataclasses.fields(hint))
    return False


def _keys_are_str(m: dict[object, object]) -> bool:
    return all(type(k) is str for k in m)


_WRITER = _Writer()


@dataclass(frozen=True)
class Gate:
    """What a payload must be before a fast decoder unpacks it: at most `max_bytes` long, and
    when `first` is given, starting with one of those bytes (the caller's limits; this module
    knows none). Without `first`, a payload that is not a map fails the envelope's first
    subscript after unpacking at most `max_bytes`: for small limits that costs less than
    testing every payload's first byte does (~2 % of a RobotState's decode)."""

    max_bytes: int
    first: frozenset[int] | None


@dataclass(frozen=True)
class Refer:
    """Where a gated decoder sends what it doubts, so that one call decodes (the caller's
    reference decoder: this module knows no refusal reasons), and an optional check of the
    decoded message against what the caller passes as `known` (its robots, say)."""

    decide: Callable[[Any], Any]
    check: Callable[[Any, Any], None] | None = None


def decoder(
    cls: type[Any],
    head: tuple[tuple[str, object], ...] = (),
    gate: Gate | None = None,
    refer: Refer | None = None,
) -> _Fn:
    """The fast decoder of dataclass `cls`: `f(unpacked)` returns an instance or raises (NotFast,
    KeyError, InvalidMessage, IndexError, ...), and then the caller asks the reference decoder.
    `head` are keys that must hold exactly these values (a message's envelope). With a `gate`,
    `f` takes the payload itself, checks it against the gate and unpacks it (one call per
    message instead of two, on the hot path). With a gate and `refer` too, `f(data, known=None)`
    is the whole decode: where the fast path doubts, it returns (or raises) what
    `refer.decide(data)` does, and with `known` it then calls `refer.check(message, known)`."""
    if refer is not None and gate is None:  # pragma: no cover - a caller's mistake
        raise TypeError("a decoder that refers its doubts takes the payload: it needs a gate")
    name = _WRITER.decoder(cls, head, gate, refer)
    _WRITER.compile()
    return typing.cast(_Fn, _WRITER.namespace[name])


def encoder(cls: type[Any], head: tuple[tuple[str, object], ...] = ()) -> _Fn:
    """The function turning an instance of dataclass `cls` into its plain map: the `head` keys
    and values first (a message's envelope), then every field in declaration order."""
    name = _WRITER.encoder(cls, head)
    _WRITER.compile()
    return typing.cast(_Fn, _WRITER.namespace[name])


def source() -> str:
    """The Python source of every generated function (for reading and debugging)."""
    return "\n\n".join(_WRITER.source)


__all__ = ["Gate", "NotFast", "Refer", "decoder", "encoder", "source"]

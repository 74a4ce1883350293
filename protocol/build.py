"""Building frozen messages without their `__init__`: for the producers of the robot streams.

A frozen dataclass's `__init__` assigns through `object.__setattr__`, one call per field, which
is most of what building a small message costs; the plant builds a RobotState per robot per
tick, the controller core a Command and a RobotStatus. `constructor(cls)` returns a function
with `cls`'s own signature (defaults included) that fills a plain slotted twin of the class
(same `__slots__`, so the same memory layout), sets its `__class__` to `cls`, which Python allows
exactly for identical layouts (checked once, when the twin is made), then validates: the same
validation, raising InvalidMessage, in the one place the message classes keep it (a class that
declares its rules as data, `RULES`, has them tested inline, on the arguments, and its
`__post_init__` called for the exact error only when they fail; any other runs its
`__post_init__`). The result is an ordinary frozen instance: same type, equality, hash and repr,
and assignment raises. The fast decoders (protocol.compiled) build their results the same way.

This module knows no wire format: the controller's pure core may use it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

from protocol.ids import VALID_NAMES, str_name_problem
from protocol.messages import _checks as checks

T = TypeVar("T")

_TWINS: dict[type, type] = {}


def twin_of(cls: type[Any]) -> type:
    """A plain class with `cls`'s slots; its instances may become instances of `cls`."""
    cached = _TWINS.get(cls)
    if cached is not None:
        return cached
    slots = cls.__dict__.get("__slots__")
    if slots is None:  # pragma: no cover - every message dataclass has slots=True
        raise TypeError(f"{cls.__name__} needs slots=True to be built without __init__")
    twin = type(f"_{cls.__name__}Twin", (), {"__slots__": tuple(slots)})
    probe = twin()
    probe.__class__ = cls  # raises TypeError now, at import, if the layouts ever differ
    _TWINS[cls] = twin
    return twin


def default_of(f: dataclasses.Field[Any]) -> object:
    """A field's default (dataclasses.MISSING if none); message fields have no factories."""
    if f.default_factory is not dataclasses.MISSING:  # pragma: no cover - none in protocol v1
        raise TypeError(f"cannot build a message whose field {f.name} has a default factory")
    return f.default


def constructor(cls: type[T]) -> Callable[..., T]:
    """`cls(...)` for a frozen message dataclass: same arguments, same validation (see the
    module docs). Generated once per call: keep the function, not the call, on a hot path.

    A class compiled by mypyc (the controller's compiled core, controller.native) is returned
    as it is: its layout is not the twin's. Its `__init__` is C only where its source writes it
    out (the one dataclasses writes runs interpreted): the per-tick records do."""
    if "__mypyc_attrs__" in cls.__dict__:
        return cls
    namespace: dict[str, object] = {"_twin": twin_of(cls), "_cls": cls}
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]  # T is a dataclass, unsaid
    params = []
    for k, f in enumerate(fields):
        default = default_of(f)
        if default is dataclasses.MISSING:
            params.append(f.name)
        else:
            namespace[f"_d{k}"] = default
            params.append(f"{f.name}=_d{k}")
    lines = [f"def construct_{cls.__name__}({', '.join(params)}):", "    o = _twin()"]
    lines += [f"    o.{f.name} = {f.name}" for f in fields]
    lines.append("    o.__class__ = _cls")
    post_init = getattr(cls, "__post_init__", None)
    rules: tuple[checks.Rule, ...] = cls.__dict__.get("RULES", ())
    if post_init is not None:
        namespace["_post_init"] = post_init
        if rules:
            # Rules as data are all the class validates (protocol.messages._checks): the same
            # test on the arguments, and the class's own check, for its exact error, only when
            # it fails (two calls fewer per message).
            namespace.update(_str=str, _valid_names=VALID_NAMES, _name_problem=str_name_problem)

            def constant(value: object) -> str:
                name = f"_c{len(namespace)}"
                namespace[name] = value
                return name

            test = " and ".join(checks.passes(rule, rule.field, constant) for rule in rules)
            lines.append(f"    if not ({test}): _post_init(o)")
        else:
            lines.append("    _post_init(o)")
    lines.append("    return o")
    exec("\n".join(lines), namespace)  # noqa: S102 - source written here from the annotations
    built: Callable[..., T] = namespace[f"construct_{cls.__name__}"]  # type: ignore[assignment]
    return built


__all__ = ["constructor", "default_of", "twin_of"]

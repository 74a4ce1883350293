"""Write out the `__init__` of the compiled modules' dataclasses (the controller core's and the
plant's), in the copy of the source that tools/native.py hands to mypyc.

mypyc compiles a class's methods, but a dataclass's `__init__` is written at import by the
`dataclasses` module, with `exec`, and runs interpreted: about 1 µs to build a four-field record,
against 70 ns for the same `__init__` written in the source and compiled. The core builds a
dozen such records per robot per tick (poses, residuals, law outputs, observations), so the
build writes each one out, the way `dataclasses` would:

    def __init__(self, x: float, y: float = 0.0) -> None: object.__setattr__(self, "x", x); ...

taking the fields in order, with their defaults, setting each through `object.__setattr__` (as
a frozen dataclass's own does), then calling `__post_init__` if the class has one. The line goes
on the blank line after the class's body, so every other line keeps its number (compiled
tracebacks point at the source). `dataclasses` keeps an `__init__` a class defines.

A class is left as it is (its generated `__init__`, slower, still right) unless every part of
it is understood here: no base classes, no `init=False` or `kw_only`, no field with a default
factory, `init=False`, `InitVar` or `KW_ONLY`, and every default a literal, or a name or
attribute that is not one of the class's own fields (a default is evaluated where the
`def` is, in the class's body), and no `__setattr__` of its own (which a non-frozen dataclass's
`__init__` would call). tests/controller/test_inits.py holds the written `__init__` to the
generated one's behaviour; tests/native_build.py (for both builds) holds the compiled classes'
signatures to the source's.

This module knows Python's syntax, not the core: it reads and returns source text.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

_FIELD_OPTIONS = {"default", "repr", "hash", "compare", "metadata", "init", "kw_only"}


@dataclass(frozen=True, slots=True)
class _Field:
    name: str
    annotation: str
    default: str | None  # source text of the default; None: required


def _decorator_kwargs(node: ast.ClassDef) -> dict[str, ast.expr] | None:
    """The keywords of the class's `@dataclass(...)` (empty for a bare `@dataclass`), or None
    when it is not a dataclass."""
    for deco in node.decorator_list:
        call = deco if isinstance(deco, ast.Call) else None
        target = call.func if call is not None else deco
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", None)
        if name == "dataclass":
            return {k.arg: k.value for k in call.keywords if k.arg} if call is not None else {}
    return None


def _is_true(expr: ast.expr | None) -> bool:
    return isinstance(expr, ast.Constant) and expr.value is True


def _is_false(expr: ast.expr | None) -> bool:
    return isinstance(expr, ast.Constant) and expr.value is False


def _plain_default(expr: ast.expr, fields: set[str]) -> bool:
    """A default whose value the `def` line computes as `dataclasses` did: a literal, or a
    name or attribute chain rooted at a name that is not a field of the class."""
    if isinstance(expr, ast.Constant):
        return True
    if isinstance(expr, ast.UnaryOp) and isinstance(expr.op, ast.USub | ast.UAdd):
        return isinstance(expr.operand, ast.Constant)
    while isinstance(expr, ast.Attribute):
        expr = expr.value
    return isinstance(expr, ast.Name) and expr.id not in fields


def _fields(node: ast.ClassDef) -> list[_Field] | None:
    """The class's fields, or None when one of them is beyond this module (see its docs)."""
    found: list[_Field] = []
    annotated = [s for s in node.body if isinstance(s, ast.AnnAssign)]
    names = {s.target.id for s in annotated if isinstance(s.target, ast.Name)}
    for stmt in annotated:
        if not isinstance(stmt.target, ast.Name):
            return None
        annotation = ast.unparse(stmt.annotation)
        if annotation.split("[")[0].split(".")[-1] == "ClassVar":
            continue  # not a field
        if annotation.split("[")[0].split(".")[-1] in {"InitVar", "KW_ONLY"}:
            return None
        value = stmt.value
        if isinstance(value, ast.Call) and ast.unparse(value.func).split(".")[-1] == "field":
            options = {k.arg: k.value for k in value.keywords}
            if value.args or not options.keys() <= _FIELD_OPTIONS:
                return None  # a default factory, or an option this module does not know
            if "init" in options and not _is_true(options["init"]):
                return None
            if "kw_only" in options and not _is_false(options["kw_only"]):
                return None
            value = options.get("default")
        if value is not None and not _plain_default(value, names):
            return None
        default = None if value is None else ast.unparse(value)
        found.append(_Field(stmt.target.id, annotation, default))
    defaults_seen = False
    for f in found:  # dataclasses refuses a required field after a default: so must we
        if f.default is None and defaults_seen:
            return None
        defaults_seen = defaults_seen or f.default is not None
    return found


def init_line(node: ast.ClassDef, indent: str) -> str | None:
    """The one-line `__init__` for the dataclass `node`, or None to leave it as it is."""
    kwargs = _decorator_kwargs(node)
    if kwargs is None or node.bases or node.keywords:
        return None
    if "init" in kwargs and not _is_true(kwargs["init"]):
        return None
    if "kw_only" in kwargs and not _is_false(kwargs["kw_only"]):
        return None
    defined = {s.name for s in node.body if isinstance(s, ast.FunctionDef)}
    if "__init__" in defined or "__setattr__" in defined:
        return None  # its own __init__; or assignments that do more than set a slot
    fields = _fields(node)
    if fields is None:
        return None
    params = ["self"] + [
        f"{f.name}: {f.annotation}" + ("" if f.default is None else f" = {f.default}")
        for f in fields
    ]
    body = [f"object.__setattr__(self, {f.name!r}, {f.name})" for f in fields]
    if "__post_init__" in defined:
        body.append("self.__post_init__()")
    return f"{indent}def __init__({', '.join(params)}) -> None: {'; '.join(body or ['pass'])}"


def _blank_after(lines: list[str], end: int) -> int | None:
    """The index of the first blank line after a class body ending at line `end` (1-based),
    past comments only; None when code or the end of the file comes first."""
    for i in range(end, len(lines)):
        text = lines[i].strip()
        if not text:
            return i
        if not text.startswith("#"):
            return None
    return None


def written_out(source: str) -> tuple[str, list[str]]:
    """`source` with an `__init__` written into each module-level dataclass this module
    understands, on the first blank line after its body; and the names of those classes.
    Nothing changes in a module without `from __future__ import annotations`: the written
    signature carries the fields' annotations, which must not be evaluated."""
    tree = ast.parse(source)
    future = any(
        isinstance(n, ast.ImportFrom)
        and n.module == "__future__"
        and any(a.name == "annotations" for a in n.names)
        for n in tree.body
    )
    lines = source.split("\n")
    done: list[str] = []
    for node in tree.body if future else []:
        if not isinstance(node, ast.ClassDef) or node.end_lineno is None:
            continue
        line = init_line(node, " " * (node.col_offset + 4))
        blank = _blank_after(lines, node.end_lineno)
        if line is not None and blank is not None:
            lines[blank] = line
            done.append(node.name)
    return "\n".join(lines), done

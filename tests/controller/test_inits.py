"""tools/inits.py: the `__init__` a compiled build writes into a dataclass behaves as
the one `dataclasses` writes, keeps every line where it was, and is written only where it can
be right."""

from __future__ import annotations

import dataclasses
import sys
import types
from typing import Any

import pytest

from controller.native import BUILD as CORE_BUILD
from ftccli.native import Build
from plant.native import BUILD as PLANT_BUILD
from tools.inits import written_out

pytestmark = pytest.mark.timeout(60)

SAMPLE = '''\
from __future__ import annotations

import enum
from dataclasses import KW_ONLY, InitVar, dataclass, field
from typing import ClassVar

LIMIT = 7.5


class Colour(enum.Enum):
    RED = "red"


@dataclass(frozen=True, slots=True)
class Plain:
    """Positional, then defaults of every plain kind."""

    a: float
    b: str | None
    c: int = 3
    d: float = -1.5
    e: Colour = Colour.RED
    f: float = LIMIT
    g: tuple[int, ...] | None = None
    h: bool = field(default=True, repr=False)
    unit: ClassVar[str] = "m"  # not a field
    # a comment after the last field, before the blank line


@dataclass(frozen=True)
class Checked:
    x: float

    def __post_init__(self) -> None:
        if self.x < 0:
            raise ValueError("x must be >= 0")


@dataclass
class Mutable:
    n: int = 0


@dataclass(frozen=True)
class Factory:
    items: list[int] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class KeywordsOnly:
    k: int


@dataclass(frozen=True)
class Base:
    a: int


@dataclass(frozen=True)
class Derived(Base):
    b: int


@dataclass(frozen=True)
class WithInitVar:
    a: int
    scale: InitVar[int]


@dataclass(frozen=True)
class SplitByKwOnly:
    a: int
    _: KW_ONLY
    b: int = 0


@dataclass(frozen=True)
class CallDefault:
    a: tuple[int, ...] = tuple()


@dataclass(frozen=True)
class Hidden:
    a: int = field(default=0, init=False)


@dataclass(frozen=True)
class Own:
    a: int

    def __init__(self, a: int) -> None:
        object.__setattr__(self, "a", a * 2)


@dataclass
class Watched:
    a: int

    def __setattr__(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value * 2)


class NotADataclass:
    a: int = 0
'''

WRITTEN = ["Plain", "Checked", "Mutable", "Base"]  # Derived: its generated init takes Base's


def _load(source: str) -> dict[str, Any]:
    module = types.ModuleType("_inits_sample")
    sys.modules[module.__name__] = module  # dataclasses looks the module up (ClassVar)
    try:
        exec(compile(source, "sample.py", "exec"), module.__dict__)  # noqa: S102 - our own text
    finally:
        del sys.modules[module.__name__]
    return module.__dict__


def test_it_writes_only_what_it_can_write_right_and_moves_no_line() -> None:
    text, done = written_out(SAMPLE)
    assert done == WRITTEN
    before, after = SAMPLE.split("\n"), text.split("\n")
    assert len(after) == len(before)
    changed = [i for i, (a, b) in enumerate(zip(before, after, strict=True)) if a != b]
    assert len(changed) == len(WRITTEN)
    assert all(before[i] == "" and after[i].startswith("    def __init__(self") for i in changed)


def _outcome(cls: type, *args: object, **kwargs: object) -> tuple[str, object]:
    try:
        made = cls(*args, **kwargs)
    except Exception as error:  # noqa: BLE001 - the kind of refusal is what is compared
        return ("raises", type(error).__name__)
    # Each load makes its own classes (Colour too): their instances compare by what they show.
    return ("made", (repr(made), repr(dataclasses.astuple(made))))


@pytest.mark.parametrize(
    ("name", "args", "kwargs"),
    [
        ("Plain", (1.0, "s"), {}),
        ("Plain", (1.0, None, 4, 2.0, None, 0.5, (1, 2), False), {}),
        ("Plain", (), {"b": "s", "a": 2.0, "h": False, "f": 1.0}),
        ("Plain", (1.0,), {}),  # a required field missing
        ("Plain", (1.0, "s", 1, 1.0, None, 1.0, None, True, "one too many"), {}),
        ("Plain", (1.0, "s"), {"a": 2.0}),  # given twice
        ("Plain", (1.0, "s"), {"unit": "cm"}),  # a class variable is no parameter
        ("Checked", (1.0,), {}),
        ("Checked", (-1.0,), {}),  # __post_init__ runs, and refuses
        ("Mutable", (), {}),
        ("Mutable", (5,), {}),
    ],
)
def test_a_written_init_behaves_as_the_generated_one(
    name: str, args: tuple[object, ...], kwargs: dict[str, object]
) -> None:
    generated, written = _load(SAMPLE)[name], _load(written_out(SAMPLE)[0])[name]
    assert generated.__init__ is not written.__init__
    assert _outcome(written, *args, **kwargs) == _outcome(generated, *args, **kwargs)


def test_a_written_init_keeps_the_class_frozen_and_its_defaults() -> None:
    generated, written = _load(SAMPLE)["Plain"], _load(written_out(SAMPLE)[0])["Plain"]
    made = written(1.0, "s")
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.a = 2.0
    assert made == written(1.0, "s") and hash(made) == hash(generated(1.0, "s"))
    assert written.unit == "m" and made.f == 7.5


@pytest.mark.parametrize(("build", "least"), [(CORE_BUILD, 15), (PLANT_BUILD, 7)])
def test_every_compiled_module_keeps_its_lines_and_compiles(build: Build, least: int) -> None:
    written = 0
    for module in build.modules:
        source = build.source_path(module).read_text(encoding="utf-8")
        text, done = written_out(source)
        assert len(text.split("\n")) == len(source.split("\n")), module
        compile(text, module, "exec")
        written += len(done)
    assert written >= least  # the records built per tick or step among them

"""Immutable, validated values: the one place where every input number is checked.

Every parameter, scenario and file record of quadftc is a frozen pydantic dataclass
made with :func:`frozen`. The same validation runs whether a value comes from the
Python API, a TOML or CSV file, the command line or a campaign spec, so a value the
API refuses is refused everywhere with the same message. Numbers are strict (a bool
or a string is not a number), finite, and bounded by what physics and the machine
allow (the bounds are in the field declarations).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from typing import Annotated, Any, TypeVar, dataclass_transform

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as _pydantic_dataclass

CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False, arbitrary_types_allowed=False)

T = TypeVar("T")

# Bounds that the machine sets (see docs/limits.md).
MAX_DURATION_S = 3600.0  # one hour: longer than any quadrotor battery lasts
MIN_DT_S = 1e-4
MAX_DT_S = 1e-2
MAX_SEED = 2**32 - 1


class InputError(ValueError):
    """Bad user input, reported in one line that names the value (CLI exit status 2)."""


class PhysicsWarning(UserWarning):
    """A value that is unusual but physically possible (e.g. measured inertia slightly
    outside the triangle inequality)."""


@dataclass_transform(frozen_default=True, field_specifiers=(Field,))
def frozen(cls: type[T]) -> type[T]:
    """Make cls a frozen, validated (pydantic) dataclass with quadftc's strict config."""
    return _pydantic_dataclass(frozen=True, config=CONFIG)(cls)  # type: ignore[return-value]


def bounds(ge: float | None = None, le: float | None = None, *, gt: float | None = None,
           lt: float | None = None) -> Any:
    """Field spec of a strict, bounded number: `Annotated[float, bounds(0.0, 1.0)]` (an int
    is accepted as a float; bools and strings are not numbers; floats are finite by CONFIG)."""
    return Field(strict=True, ge=ge, le=le, gt=gt, lt=lt)


def _numpy_bool(v: Any) -> Any:
    """numpy's bool as Python's (numpy.bool_ is not a bool subclass); anything else as is."""
    return bool(v) if isinstance(v, np.bool_) else v


# A strict boolean: true or false only (TOML's 1 or a string "yes" is not a flag; numpy's
# bool is one).
Flag = Annotated[bool, BeforeValidator(_numpy_bool), Field(strict=True)]


def near_hint(value: object, names: list[str], form: str = "'{}'") -> str:
    """' (did you mean ...?)' with the name closest to value (difflib), or '' if none is."""
    near = difflib.get_close_matches(str(value), names, n=1)
    return f" (did you mean {form.format(near[0])}?)" if near else ""


def check_range(name: str, r: tuple[float, float]) -> None:
    """A [min, max] range in that order (ValueError naming it otherwise)."""
    if r[0] > r[1]:
        raise ValueError(f"{name} must have min <= max, got {list(r)}")


def replace(obj: T, **changes: Any) -> T:
    """A copy of a frozen value with some fields changed; the copy is validated again."""
    return dataclasses.replace(obj, **changes)  # type: ignore[type-var]


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _tag(part: object) -> bool:
    """A location part that is pydantic's name for a validator or a union's member
    ("function-after[...]", "tuple[literal[...], ...]", "[key]"), not a key."""
    return isinstance(part, str) and (part.startswith("function-") or "[" in part)


def _union_error(errors: list[Any]) -> tuple[Any, str]:
    """The first error, or where it lies in a union (a key that takes a list or a table,
    say) the member's error that got furthest into the value; members that all failed on
    the value's type at once give their messages joined ("a valid dictionary or ...")."""
    first = errors[0]
    cut = next((i for i, p in enumerate(first["loc"]) if _tag(p)
                and not str(p).startswith("function-")), None)
    if cut is None:
        return first, str(first["msg"])
    same = [e for e in errors if tuple(e["loc"][:cut]) == tuple(first["loc"][:cut])
            and len(e["loc"]) > cut and _tag(e["loc"][cut])]
    depth = max(len(e["loc"]) for e in same)
    deepest = [e for e in same if len(e["loc"]) == depth]
    msgs = list(dict.fromkeys(str(e["msg"]) for e in deepest))
    return deepest[0], msgs[0] + "".join(" or " + m.removeprefix("Input should be ")
                                         for m in msgs[1:])


# pydantic's names for the shapes a TOML file writes as an array and a table
TOML_SHAPES = {"a valid tuple": "a list", "a valid list": "a list",
               "a valid dictionary": "a table"}


def explain(err: ValidationError, where: str = "", key_prefix: str = "") -> str:
    """One line naming the first bad key and value of a pydantic ValidationError; key_prefix
    (e.g. 'faults.') goes before the key's name."""
    e, msg = _union_error(err.errors(include_url=False))
    loc = ".".join(str(p) for p in e["loc"] if not _tag(p))
    loc = key_prefix + loc if loc else key_prefix.rstrip(".")
    if msg.startswith("Value error, "):  # our own checks already name key and value
        text = msg[len("Value error, "):]
        return f"{where}{text}" if not loc else f"{where}{loc}: {text}"
    msg = msg[0].lower() + msg[1:]
    for name, shape in TOML_SHAPES.items():
        msg = msg.replace(name, shape)
    got = e.get("input")
    key = f"key '{loc}'" if loc else "value"
    if e["type"] == "missing":
        return f"{where}missing {key}"
    if e["type"] in ("unexpected_keyword_argument", "extra_forbidden"):
        return f"{where}unknown {key}"
    return f"{where}{key}: {msg}, got {_short(got)}"


def validate(kind: type[T], data: Any, where: str = "") -> T:
    """Validate a dict (e.g. a parsed TOML table) as `kind`; InputError names key and value."""
    try:
        return TypeAdapter(kind).validate_python(data)
    except ValidationError as e:
        raise InputError(explain(e, where)) from None


def key_values(option: str, text: str, names: list[str],
               data: dict[str, str] | None = None) -> dict[str, str]:
    """The ``key=value,...`` text of a command-line option as {key: value} (stripped), added
    to data (a key already there counts as given twice); InputError names the bad part."""
    out = {} if data is None else data
    for part in text.split(","):
        key, sep, value = (x.strip() for x in part.partition("="))
        if not sep or key not in names:
            raise InputError(f"{option} {text!r}: expected key=value pairs with keys "
                             f"{', '.join(names)}; got {part!r}")
        if key in out:
            raise InputError(f"{option} {text!r}: key '{key}' given twice")
        out[key] = value
    return out


def finite_or_none(v: Any) -> float | None:
    """A JSON-safe number: None for None, NaN or infinity (JSON has no NaN)."""
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def warn(message: str) -> None:
    warnings.warn(message, PhysicsWarning, stacklevel=3)

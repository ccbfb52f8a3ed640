"""One value against its key's :class:`~fpijax.config._schema.KeySpec`: type, range, canonical form.
"""

from __future__ import annotations

import math
import numbers
import re
from typing import Any

from fpijax._errors import ConfigError, describe, key_text
from fpijax.config._schema import KeySpec

_NOT_A_NUMBER_HINTS = (
    (re.compile(r"[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?"),
     "YAML 1.2 reads 1:30 as text, not as sexagesimal 90"),
    (re.compile(r"[-+]?0[0-9]+"),
     "a leading zero is ambiguous (YAML 1.1 octal, YAML 1.2 decimal), so it stays text: "
     "write the number without it"),
    (re.compile(r"[-+]?[0-9.][0-9_.]*_[0-9_.]*(?:[eE][-+]?[0-9_]+)?"),
     "underscores in numbers are not allowed: write 1000, not 1_000"),
    (re.compile(r"yes|no|on|off|y|n", re.I), "YAML 1.2 reads yes/no/on/off as text"),
)


def _hint(value: Any) -> str:
    if not isinstance(value, str) or len(value) > 60:
        return ""
    for pattern, hint in _NOT_A_NUMBER_HINTS:
        if pattern.fullmatch(value.strip()):
            return f" ({hint})"
    return ""


# Magnitudes below this are refused in every numeric key (0 itself is fine where the range
# allows it): subnormal floats (< 2.2e-308) have lost digits, and anything near them makes
# a divisor of overflow.
_TINIEST = 1e-300


def is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def coerce(spec: KeySpec, value: Any) -> Any:
    """Check one value's type and range against ``spec``; return it in canonical form."""
    key = spec.key

    def refuse(allowed):
        raise ConfigError(
            f"{key_text(key)}: got {describe(value)}; allowed: {allowed}{_hint(value)}"
        )

    def number(v, what="a number"):
        if not is_number(v):
            refuse(what)
        try:
            v = float(v)
        except (OverflowError, ValueError, TypeError):
            refuse(f"a finite {what.removeprefix('a ')}")
        if not math.isfinite(v):
            refuse(f"a finite {what.removeprefix('a ')}")
        if 0.0 < abs(v) < _TINIEST:
            refuse(f"{what} (0 or at least {_TINIEST:.0e} in magnitude: subnormal floats "
                   "lose their precision)")
        return v

    if spec.kind == "bool":
        if type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_"):
            value = bool(value)
        if not isinstance(value, bool):
            refuse("true or false")
        return value
    if spec.kind == "int":
        if is_number(value) and isinstance(value, numbers.Integral):
            whole = int(value)
        elif is_number(value) and math.isfinite(float(value)) and float(value).is_integer():
            whole = int(float(value))
        else:
            refuse(spec.span.allowed if spec.span else "an integer")
        problem = spec.check(whole)
        if problem:
            refuse(problem)
        return whole
    if spec.kind == "str":
        if not isinstance(value, str):
            refuse("a string")
        problem = spec.check(value)
        if problem:
            refuse(problem)
        return value
    if spec.kind == "optional":
        if value is None:
            return None
        what = f"{spec.span.allowed} or null" if spec.span else "a number or null"
        v = number(value, what)
        if spec.check(v):
            refuse(what)
        return v
    if spec.kind == "vector":
        one = spec.span.allowed.replace("a number", "one number") if spec.span else "one number"
        what = f"{one}, or a list of {spec.length} such numbers"
        if isinstance(value, (list, tuple)):
            if len(value) != spec.length:
                refuse(what)
            vals = [number(v, what) for v in value]
            if any(spec.check(v) for v in vals):
                refuse(what)
            return vals
        v = number(value, what)
        if spec.check(v):
            refuse(what)
        return v
    v = number(value, spec.span.allowed if spec.span else "a number")
    problem = spec.check(v)
    if problem:
        refuse(problem)
    return v

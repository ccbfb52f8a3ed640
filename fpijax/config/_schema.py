"""The keys of a config: what each dotted key accepts (:class:`KeySpec`), generated from the
declarations (plant, model form, nominal, law, kinematic design) and the common keys below.

Every numeric key has a finite range. Plant and model parameters take theirs from the
plant's declaration (Param.low/high). The ranges of the common keys are wide enough for any
of the shipped plants' regimes and narrow enough that float64 arithmetic stays meaningful:
no magnitude reaches 1e30, where y_N + x or r/D lose every digit, and the horizon holds at
most MAX_CYCLES cycles. `fpijax keys` lists every range.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fpijax._kinematic import Kinematic
from fpijax._law import Law
from fpijax._nominal import Nominal
from fpijax._plant import Plant
from fpijax._simulate import CONTROLLER_DEFAULTS, SIMULATION_DEFAULTS
from fpijax.kinematics import DEFAULT as DEFAULT_KINEMATIC
from fpijax.kinematics import get_kinematic, kinematic_names
from fpijax.laws import get_law, law_names
from fpijax.nominals import get_nominal, nominal_kinds
from fpijax.nominals._scale import scaled_range
from fpijax.plants import plant_types

# --------------------------------------------------------------------------------------
# Keys.  A KeySpec says what one dotted key accepts; the schema of a config is a dict of
# them, generated from the plant type and the nominal kind.
#
# Every numeric key has a finite range. Plant and model parameters take theirs from the
# plant's declaration (Param.low/high). The ranges of the common keys below are wide
# enough for any of the shipped plants' regimes and narrow enough that float64 arithmetic
# stays meaningful: no magnitude reaches 1e30, where y_N + x or r/D lose every digit, and
# the horizon holds at most MAX_CYCLES cycles. `fpijax keys` lists every range.
# --------------------------------------------------------------------------------------

# Value kinds: "float", "int", "bool", "str", "optional" (a number or null), and
# "vector" (one number, or a list of ``length`` numbers).
Check = Callable[[Any], "str | None"]

MAX_CYCLES = 10**9  # N = round(t_end / dt)
MAX_NAME = 100  # characters of ``name`` (it names the results directory)


def _any(x):
    return None


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Span:
    """A closed range [low, high] (``(low, high]`` with ``open_low``), as a Check."""

    low: float
    high: float
    open_low: bool = False
    unit: str = ""
    integer: bool = False

    @property
    def text(self) -> str:
        if self.integer:
            lo, hi = (f"{int(v)}" if abs(v) < 1e6 else _fmt(v) for v in (self.low, self.high))
            return f"[{lo}, {hi}]"
        return f"{'(' if self.open_low else '['}{_fmt(self.low)}, {_fmt(self.high)}]"

    @property
    def allowed(self) -> str:
        what = "an integer" if self.integer else "a number"
        return f"{what} in {self.text} {self.unit}".rstrip()

    def ok(self, x) -> bool:
        low_ok = x > self.low if self.open_low else x >= self.low
        return bool(low_ok and x <= self.high)

    def __call__(self, x) -> str | None:
        return None if self.ok(x) else self.allowed


@dataclass(frozen=True)
class _Choice:
    """One of a few allowed strings, as a Check (a class, not a closure: configs pickle)."""

    allowed: tuple[str, ...]

    def __call__(self, x) -> str | None:
        return None if x in self.allowed else "one of " + ", ".join(map(repr, self.allowed))


def _choice(*allowed: str) -> Check:
    return _Choice(tuple(allowed))


def _int_range(lo: int, hi: int, unit: str = "") -> Span:
    return Span(lo, hi, unit=unit, integer=True)


def _param_check(param) -> Span:
    """The declared range of a plant parameter (the same rule as Param.problem)."""
    return Span(param.low, param.high, param.positive, param.unit)


class _Required:
    def __repr__(self):
        return "(required)"

    def __reduce__(self):  # the one sentinel, also after pickle and copy
        return "REQUIRED"


REQUIRED = _Required()


@dataclass(frozen=True)
class KeySpec:
    """What one dotted key accepts: its kind, range check, default, unit and meaning."""

    key: str
    default: Any
    kind: str = "float"
    check: Check = _any
    unit: str = ""
    doc: str = ""
    length: int = 1  # components of a "vector" key

    @property
    def numeric(self) -> bool:
        return self.kind in ("float", "int", "vector")

    @property
    def span(self) -> Span | None:
        """The key's range, where it is one (numeric keys), else None."""
        return self.check if isinstance(self.check, Span) else None

    @property
    def allowed(self) -> str:
        """What the key accepts, in words (the range of ``fpijax keys``)."""
        if self.span is not None:
            text = f"{self.span.text} {self.unit}".rstrip()
            if self.kind == "vector" and self.length > 1:
                text += f", or a list of {self.length}"
            if self.kind == "optional":
                text += " or null"
            return text
        if self.kind == "bool":
            return "true or false"
        problem = self.check(object())
        return problem.removeprefix("one of ") if problem else ""


# Common keys with their defaults and ranges (low, high, open low); the plant type may
# override the defaults. Units: {t} time, {y} output, {u} input, {r} the output's r-th
# derivative (the units of Λ^r y).
_CONTROLLER = (
    ("Lambda", CONTROLLER_DEFAULTS["Lambda"], "vector", (0.0, 1e6, True), "1/{t}",
     "backstepping pole Λ, or a list of r + 1"),
    ("adaptive", CONTROLLER_DEFAULTS["adaptive"], "bool", None, "", "apply the adaptive law"),
    ("start", CONTROLLER_DEFAULTS["start"], "int", (0, MAX_CYCLES), "cycles",
     "first adaptive cycle (past the last cycle: never adapts)"),
    ("D", CONTROLLER_DEFAULTS["D"], "float", (1e-9, 1e12, False), "{r}",
     "augmentation norm for r (and σ_d)"),
    ("D_q", CONTROLLER_DEFAULTS["D_q"], "float", (1e-9, 1e12, False), "{u}",
     "augmentation norm for Q in σ_q"),
    ("response", CONTROLLER_DEFAULTS["response"], "str", _choice("average", "start"), "",
     "'average': cycle average of y^(r); 'start': y^(r)(s_n, Q_n)"),
    ("kinematic", DEFAULT_KINEMATIC, "str", None, "",
     "kinematic design: backstepping or sliding (its keys follow it)"),
    ("law", "rotation", "str", None, "", "adaptive law: rotation or rfpt (its keys follow it)"),
)
DEFAULT_LAW = "rotation"
_SIMULATION = (
    ("dt", SIMULATION_DEFAULTS["dt"], "float", (1e-9, 1e4, False), "{t}",
     "control cycle τ (t_end / dt at most 1e9 cycles)"),
    ("t_end", SIMULATION_DEFAULTS["t_end"], "float", (1e-9, 1e9, False), "{t}", "horizon"),
    ("substeps", SIMULATION_DEFAULTS["substeps"], "int", (1, 1000), "", "RK4 substeps per cycle"),
    ("t_skip", SIMULATION_DEFAULTS["t_skip"], "float", (0.0, 1e9, False), "{t}",
     "summaries cover cycles with t_n >= t_skip (at most the last cycle's time)"),
    ("error_limit", SIMULATION_DEFAULTS["error_limit"], "float", (0.0, 1e12, True), "{y}",
     "max |e0| above this is divergence"),
)
# initial.* (any state, in its unit), or null for "from the nominal".
_INITIAL_RANGE = (-1e9, 1e9, False)
SECTIONS = ("plant", "model", "nominal", "controller", "simulation", "initial")
# Sections owned by other commands: `run` carries them along without reading them.
RESERVED = ("sweep", "identify", "gsa")
# The settings of `fpijax identifiability` and `fpijax design`, read by those analyses.
RESERVED = (*RESERVED, "identifiability", "design")
DEFAULT_PLANT = "two_mass"


def _units(plant: Plant) -> dict[str, str]:
    y, u, t = plant.unit("y"), plant.unit("u"), plant.unit("t")
    r = f"{y}/{t}^{plant.order}" if y else ""
    # {s}: the unit of y^(r−1) (a sliding surface's)
    below = plant.order - 1
    s = (f"{y}/{t}^{below}" if below > 1 else f"{y}/{t}" if below else y) if y else ""
    return {"y": y, "u": u, "t": t, "r": r, "s": s}


def _declared_keys(decl, section: str, units, overrides) -> dict[str, KeySpec]:
    """The keys of a law's or kinematic design's own parameters (``controller.<name>``)."""
    out = {}
    for name, param in decl.params.items():
        unit = param.unit.format(**units)
        default = overrides.get(name, param.default)
        if isinstance(default, float) and math.isnan(default):
            default = REQUIRED  # no global default: the plant or the config gives it
        out[f"{section}.{name}"] = KeySpec(
            f"{section}.{name}", default, "float",
            Span(param.low, param.high, param.positive, unit), unit,
            f"{param.doc} ({decl.name})".strip(),
        )
    return out


def schema(plant: Plant, nominal_kind: str | Nominal, law: Law | None = None,
           kinematic: Kinematic | None = None, model: Plant | None = None) -> dict[str, KeySpec]:
    """Every key of a config of this plant type, nominal kind, law, kinematic design and model
    type (by default the default ones; the model's: the plant type), with its default."""
    law = get_law(DEFAULT_LAW) if law is None else law
    kinematic = get_kinematic(DEFAULT_KINEMATIC) if kinematic is None else kinematic
    model = plant if model is None else model
    out: dict[str, KeySpec] = {}
    units = _units(plant)
    out["plant.type"] = KeySpec(
        "plant.type", plant.name, "str", _choice(*plant_types()), "", "plant type"
    )
    out["model.type"] = KeySpec(
        "model.type", plant.name, "str", _choice(*plant_types()), "",
        "the plant declaration the controller's model uses (a model form)",
    )
    for section, owner in (("plant", plant), ("model", model)):
        for name, param in owner.params.items():
            if section == "model" and param.plant_only:
                continue
            out[f"{section}.{name}"] = KeySpec(
                f"{section}.{name}", param.default, "float", _param_check(param), param.unit,
                param.doc + (" (exact plant only)" if param.plant_only else ""),
            )
    kind = nominal_kind if isinstance(nominal_kind, Nominal) else get_nominal(nominal_kind)
    given = dict(plant.defaults.get("nominal", {}))
    own = given.pop("kind", None) == kind.name
    defaults = {**kind.defaults, **(given if own else {})}
    kinds = nominal_kinds()
    out["nominal.kind"] = KeySpec(
        "nominal.kind", plant.defaults.get("nominal", {}).get("kind", "vdp"), "str",
        _choice(*kinds), "", "nominal trajectory: " + ", ".join(kinds),
    )
    m = plant.inputs if kind.vector_keys else 1
    for key, param in kind.params.items():
        unit = kind.unit_of(key, units["y"], units["t"])
        out[f"nominal.{key}"] = KeySpec(
            f"nominal.{key}", defaults.get(key, REQUIRED), "vector" if m > 1 else "float",
            Span(*scaled_range(param, plant, kind), param.positive, unit), unit,
            param.doc or f"{kind.name} {key}", m,
        )
    for section, table in (("controller", _CONTROLLER), ("simulation", _SIMULATION)):
        overrides = plant.defaults.get(section, {})
        for name, default, kind_, rule, unit, doc in table:
            length = plant.order + 1 if name == "Lambda" else 1
            unit = unit.format(**units)
            if name == "Lambda" and not kinematic.lambda_list:
                kind_, length = "float", 1
                doc = f"pole Λ of {kinematic.name} (one number: a list is refused)"
            if name == "law":
                rule = _choice(*law_names())
            elif name == "kinematic":
                rule = _choice(*kinematic_names())
            if rule is None:
                check = _any
            elif callable(rule):
                check = rule
            elif kind_ == "int":
                check = _int_range(*rule, unit=unit if unit != "cycles" else "")
            else:
                check = Span(*rule, unit=unit)
            out[f"{section}.{name}"] = KeySpec(
                f"{section}.{name}", overrides.get(name, default), kind_, check, unit, doc, length,
            )
            if section == "controller" and name in ("law", "kinematic"):
                decl = law if name == "law" else kinematic
                out.update(_declared_keys(decl, section, units, overrides))
    for state in plant.states:
        unit = plant.unit(state)
        out[f"initial.{state}"] = KeySpec(
            f"initial.{state}", None, "optional", Span(*_INITIAL_RANGE, unit=unit), unit,
            f"initial {state} (null: from the nominal)",
        )
    return out

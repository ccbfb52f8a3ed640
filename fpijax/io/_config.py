"""YAML configuration → a validated :class:`Config`, before any computation.

The schema is generated from the declarations: the plant type's parameters (default, unit,
range), its state names (``initial.*``), its per-plant defaults of the other sections, the
nominal kind's keys, the selected adaptive law's and kinematic design's own keys
(``controller.law``, ``controller.kinematic``: a law's keys exist only while it is
selected), and the common controller and simulation keys below. Every key is
spelled as in docs/method.md (``plant.m2``, ``controller.D_q``, ...). A key left out takes its
default, so a config holding only ``name: x`` is the paper preset. Anything unknown,
mistyped or non-physical raises :class:`ConfigError`, whose message names the key, the value
(capped by :func:`describe`) and what is allowed.

Validation is complete and early:
- every numeric key has a finite range: plant and model parameters from their declaration,
  the nominal's keys from its declaration (:class:`~fpijax.Nominal` params), the controller,
  simulation and initial keys from the tables below; ``fpijax keys`` lists them all. Integer
  keys take whole numbers in range; subnormal magnitudes are refused everywhere;
- cross-key rules: dt <= t_end, at most :data:`MAX_CYCLES` cycles, and t_skip at most the
  last cycle's time (so the summaries cover a cycle). :func:`check_point` and the vectorized
  :func:`check_points` apply the same rules to grid points, naming the point;
- :func:`estimate_memory`, :func:`estimate_disk` and :func:`check_resources` size a run or
  sweep before it computes.
Files are read by the hardened loader of :mod:`fpijax.io._yaml` (strict UTF-8, 1 MiB, depth
and alias limits, duplicate keys refused, YAML 1.2 scalars).

This module imports no JAX, so ``fpijax check``, ``fpijax keys`` and ``--help`` stay fast.

Choice: hand-written validation rather than pydantic. The schema changes with ``plant.type``
and ``nominal.kind`` (resolved first, from the raw mapping), and every refusal must read
"key: got value; allowed: ..." with the range from the declaration; pydantic's generated
messages would have to be caught and rewritten one by one, for a few dozen lines saved.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import reprlib
import shutil
import stat
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fpijax._filekind import file_kind
from fpijax._form import form_problem
from fpijax._kinematic import DEFAULT as DEFAULT_KINEMATIC
from fpijax._kinematic import Kinematic, get_kinematic, kinematic_names
from fpijax._law import Law, get_law, law_names
from fpijax._names import RESULT_NAMES, SIGNAL_TRACES, trace_names
from fpijax._nominal import Nominal, get_nominal, nominal_kinds, register_nominal
from fpijax._plant import Plant, get_plant, plant_types, register
from fpijax._register import register as register_declaration
from fpijax.io._yaml import MAX_BYTES, MAX_DEPTH, YamlError, clip, decode, loads


class ConfigError(ValueError):
    """A configuration that fpijax refuses. The CLI prints it and exits with code 2.

    The message is at most about :data:`MESSAGE_LIMIT` characters whoever raises it: a longer
    one (a value echoed without :func:`describe`) keeps its head and its tail ("allowed:
    ...") and says how much of the middle was cut."""

    def __init__(self, *args):
        if len(args) == 1 and isinstance(args[0], str) and len(args[0]) > MESSAGE_LIMIT:
            text = args[0]
            head, tail = MESSAGE_LIMIT * 2 // 3, MESSAGE_LIMIT // 3
            args = (f"{text[:head]} ... ({len(text) - head - tail} characters cut) ... "
                    f"{text[-tail:]}",)
        super().__init__(*args)


MESSAGE_LIMIT = 1200


# --------------------------------------------------------------------------------------
# YAML loading: fpijax/io/_yaml.py (YAML 1.2 core-schema scalars, so `1e-4` is a float and
# `1:30`, `010`, `1_000`, `yes` are text; strict UTF-8; size, depth and alias limits;
# duplicate keys refused).
# --------------------------------------------------------------------------------------


def parse_yaml(text: str, where: str = "YAML") -> Any:
    """Parse YAML text under the rules of :mod:`fpijax.io._yaml` (ConfigError otherwise)."""
    try:
        return loads(text)
    except YamlError as exc:
        raise ConfigError(f"{where}: {exc}") from None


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


def _choice(*allowed: str) -> Check:
    text = "one of " + ", ".join(repr(a) for a in allowed)
    return lambda x: None if x in allowed else text


def _int_range(lo: int, hi: int, unit: str = "") -> Span:
    return Span(lo, hi, unit=unit, integer=True)


def _param_check(param) -> Span:
    """The declared range of a plant parameter (the same rule as Param.problem)."""
    return Span(param.low, param.high, param.positive, param.unit)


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
    ("Lambda", 20.0, "vector", (0.0, 1e6, True), "1/{t}",
     "backstepping pole Λ, or a list of r + 1"),
    ("adaptive", True, "bool", None, "", "apply the adaptive law"),
    ("start", 1, "int", (0, MAX_CYCLES), "cycles",
     "first adaptive cycle (past the last cycle: never adapts)"),
    ("D", 1.0e4, "float", (1e-9, 1e12, False), "{r}", "augmentation norm for r (and σ_d)"),
    ("D_q", 1.0e3, "float", (1e-9, 1e12, False), "{u}", "augmentation norm for Q in σ_q"),
    ("response", "average", "str", _choice("average", "start"), "",
     "'average': cycle average of y^(r); 'start': y^(r)(s_n, Q_n)"),
    ("kinematic", DEFAULT_KINEMATIC, "str", None, "",
     "kinematic design: backstepping or sliding (its keys follow it)"),
    ("law", "rotation", "str", None, "", "adaptive law: rotation or rfpt (its keys follow it)"),
)
DEFAULT_LAW = "rotation"
_SIMULATION = (
    ("dt", 1.0e-3, "float", (1e-9, 1e4, False), "{t}",
     "control cycle τ (t_end / dt at most 1e9 cycles)"),
    ("t_end", 10.0, "float", (1e-9, 1e9, False), "{t}", "horizon"),
    ("substeps", 4, "int", (1, 1000), "", "RK4 substeps per cycle"),
    ("t_skip", 0.0, "float", (0.0, 1e9, False), "{t}",
     "summaries cover cycles with t_n >= t_skip (at most the last cycle's time)"),
    ("error_limit", 1.0, "float", (0.0, 1e12, True), "{y}",
     "max |e0| above this is divergence"),
)
# initial.* (any state, in its unit), or null for "from the nominal".
_INITIAL_RANGE = (-1e9, 1e9, False)
SECTIONS = ("plant", "model", "nominal", "controller", "simulation", "initial")
# Sections owned by other commands: `run` carries them along without reading them.
RESERVED = ("sweep", "identify", "gsa")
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
            Span(param.low, param.high, param.positive, unit), unit,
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


class _Required:
    def __repr__(self):
        return "(required)"


REQUIRED = _Required()


# --------------------------------------------------------------------------------------
# Sections and the Config.
# --------------------------------------------------------------------------------------


class Section(Mapping):
    """An immutable section of a config: a mapping with attribute access (``cfg.plant.m2``)."""

    def __init__(self, values: Mapping[str, Any]):
        object.__setattr__(self, "_values", dict(values))

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, name):
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("config sections are immutable; use Config.replace")

    def __repr__(self) -> str:
        return f"Section({self._values!r})"

    def __eq__(self, other):
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __hash__(self):
        return hash(repr(self))


@dataclass(frozen=True)
class Config:
    """One fully resolved configuration. ``sweep``/``identify``/``gsa`` are raw mappings."""

    name: str
    description: str
    plant: Section
    model: Section
    nominal: Section
    controller: Section
    simulation: Section
    initial: Section
    sweep: Mapping | None = None
    identify: Mapping | None = None
    gsa: Mapping | None = None
    keys: Mapping[str, KeySpec] = field(default_factory=dict, repr=False, compare=False)

    @property
    def plant_type(self) -> Plant:
        """The :class:`~fpijax.Plant` declaration named by ``plant.type``."""
        return get_plant(self.plant["type"])

    @property
    def model_type(self) -> Plant:
        """The declaration named by ``model.type`` (SPEC §9.2; default ``plant.type``)."""
        return get_plant(self.model.get("type", self.plant["type"]))

    @property
    def law(self) -> Law:
        """The :class:`~fpijax.Law` declaration named by ``controller.law``."""
        return get_law(self.controller["law"])

    @property
    def kinematic(self) -> Kinematic:
        """The :class:`~fpijax.Kinematic` declaration named by ``controller.kinematic``."""
        return get_kinematic(self.controller["kinematic"])

    @property
    def nominal_kind(self) -> Nominal:
        """The :class:`~fpijax.Nominal` declaration named by ``nominal.kind``."""
        return get_nominal(self.nominal["kind"])

    @property
    def n_cycles(self) -> int:
        """N = round(t_end / dt)."""
        return int(round(self.simulation.t_end / self.simulation.dt))

    def get(self, key: str) -> Any:
        """Value of a dotted key such as ``plant.m2``."""
        section, _, name = key.partition(".")
        return getattr(self, section)[name]

    def unit(self, key: str) -> str:
        spec = self.keys.get(key)
        return spec.unit if spec is not None else ""

    def replace(self, updates: Mapping[str, Any]) -> Config:
        """A validated copy with dotted keys replaced (values as Python objects)."""
        return load_config(self, updates)

    def to_dict(self) -> dict:
        """Every key with its value: what ``config.yaml`` holds."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in SECTIONS:
            out[section] = dict(getattr(self, section))
        for section in RESERVED:
            if getattr(self, section) is not None:
                out[section] = _plain(getattr(self, section))
        return out


def _plain(obj, depth: int = 0):
    """Plain dicts and lists (a deep copy); ConfigError past MAX_DEPTH (or a cycle)."""
    if depth > MAX_DEPTH:
        raise ConfigError(
            f"config: nested deeper than {MAX_DEPTH} levels (or a structure that contains "
            "itself); a config needs a handful"
        )
    if isinstance(obj, Mapping):
        return {k: _plain(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v, depth + 1) for v in obj]
    return obj


# --------------------------------------------------------------------------------------
# Building and validating.
# --------------------------------------------------------------------------------------


class _Repr(reprlib.Repr):
    """A bounded repr: long strings, big containers, deep nesting and huge integers are
    abbreviated while they are formatted, never formatted in full and then cut."""

    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxdict, self.maxlist, self.maxtuple = 3, 6, 8, 8
        self.maxset = self.maxfrozenset = self.maxdeque = self.maxarray = 8
        self.maxstring = self.maxother = 120

    def repr_str(self, x, level):
        return repr(x) if len(x) <= self.maxstring else (
            f"{x[: self.maxstring]!r}... ({len(x)} characters)"
        )

    def repr_int(self, x, level):
        if x.bit_length() > 200:
            digits = int(x.bit_length() * 0.30103) + 1
            return f"<an integer of about {digits} digits>"
        return repr(x)


_REPR = _Repr()


def describe(value: Any) -> str:
    """``repr(value)`` for an error message, at most a few hundred characters, whatever the
    value (a 300 MB string, a deeply nested alias expansion, a 5000-digit integer)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a foreign object whose repr fails
        text = f"<{type(value).__name__} object>"
    return clip(text, 300)


_describe = describe


def _key(key: Any) -> str:
    """A (dotted) key as it appears in a message, capped."""
    return clip(str(key) if isinstance(key, str) else describe(key), 120)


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


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def coerce(spec: KeySpec, value: Any) -> Any:
    """Check one value's type and range against ``spec``; return it in canonical form."""
    key = spec.key

    def refuse(allowed):
        raise ConfigError(f"{_key(key)}: got {describe(value)}; allowed: {allowed}{_hint(value)}")

    def number(v, what="a number"):
        if not _is_number(v):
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
        if _is_number(value) and isinstance(value, numbers.Integral):
            whole = int(value)
        elif _is_number(value) and math.isfinite(float(value)) and float(value).is_integer():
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


def _section_mapping(name: str, raw: Any) -> Mapping:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{name}: got {describe(raw)}; allowed: a mapping of keys to values")
    return raw


def _resolve_plant(raw_plant: Mapping, key: str = "plant.type") -> Plant:
    name = raw_plant.get("type", DEFAULT_PLANT)
    if isinstance(name, Plant):  # the Python API may pass a declaration itself
        try:
            return register(name)
        except ValueError as exc:
            raise ConfigError(f"{key}: {exc}") from None
    if not isinstance(name, str):
        raise ConfigError(f"{key}: got {describe(name)}; allowed: a string naming a plant")
    try:
        return get_plant(name)
    except KeyError:
        raise ConfigError(
            f"{key}: got {describe(name)}; allowed: one of "
            + ", ".join(repr(t) for t in plant_types())
            + " (installed packages add plants under the entry-point group 'fpijax.plants')"
        ) from None


def _resolve_model(plant: Plant, raw_model: Mapping) -> Plant:
    """The ``model.type`` declaration, refused (naming it) where it cannot model ``plant``."""
    name = raw_model.get("type", plant.name)
    if name == plant.name or name is plant:
        return plant
    model = _resolve_plant({"type": name}, key="model.type")
    problem = form_problem(plant, model)
    if problem:
        raise ConfigError(
            f"model.type: got {describe(model.name)}; it cannot be the model of plant.type "
            f"{plant.name!r}: {problem}; allowed: a plant type with the same input and output "
            "count, the same relative order and states the plant has"
        )
    return model


def _resolve_declaration(controller: dict, key: str, default: str, cls: type, get, names,
                         group: str):
    """The declaration ``controller.<key>`` names (or is: the Python API may pass the object,
    which is then registered and replaced by its name in ``controller``)."""
    value = controller.get(key, default)
    if isinstance(value, cls):
        try:
            known = get(value.name)
        except KeyError:
            known = None
        try:  # a shipped or known object stays what it is; a new one is registered
            decl = value if known is value else register_declaration(value)
        except ValueError as exc:
            raise ConfigError(f"controller.{key}: {exc}") from None
        controller[key] = decl.name
        return decl
    if not isinstance(value, str):
        raise ConfigError(
            f"controller.{key}: got {describe(value)}; allowed: a string naming a {key}, or a "
            f"fpijax.{cls.__name__}"
        )
    try:
        return get(value)
    except KeyError:
        raise ConfigError(
            f"controller.{key}: got {describe(value)}; allowed: one of "
            + ", ".join(repr(t) for t in names())
            + f" (installed packages add more under the entry-point group '{group}')"
        ) from None


def _resolve_kind(plant: Plant, raw_nominal: Mapping) -> Nominal:
    kind = raw_nominal.get("kind", plant.defaults.get("nominal", {}).get("kind", "vdp"))
    if isinstance(kind, Nominal):  # the Python API may pass a declaration itself
        try:
            return register_nominal(kind)
        except ValueError as exc:
            raise ConfigError(f"nominal.kind: {exc}") from None
    if isinstance(kind, str):
        try:
            return get_nominal(kind)
        except KeyError:
            pass
    raise ConfigError(
        f"nominal.kind: got {describe(kind)}; allowed: one of "
        + ", ".join(repr(k) for k in nominal_kinds())
        + " (or a fpijax.Nominal; installed packages add kinds under the entry-point group "
        "'fpijax.nominals')"
    )


def _build_section(name: str, raw: Mapping, keys: Mapping[str, KeySpec], plant: Plant):
    allowed = [k.split(".", 1)[1] for k in keys if k.startswith(name + ".")]
    values = {}
    for key, value in raw.items():
        dotted = f"{name}.{key}"
        if dotted not in keys:
            if name == "model" and key in plant.params:
                raise ConfigError(
                    f"{dotted}: got {describe(value)}; the approximate model form of "
                    f"{plant.name} has no {key}: it exists in the exact plant only "
                    f"(plant.{key})"
                )
            raise ConfigError(
                f"{_key(dotted)}: unknown key (value {describe(value)})"
                f"{_owner(key, raw) if name == 'controller' else ''}"
                f"{_did_you_mean(key, allowed)}; allowed keys in '{name}' for "
                f"{'model' if name == 'model' else 'plant'}.type {plant.name!r}: "
                f"{', '.join(allowed)}"
            )
        values[key] = coerce(keys[dotted], value)
    out = {}
    for key in allowed:
        if key in values:
            out[key] = values[key]
            continue
        default = keys[f"{name}.{key}"].default
        if default is REQUIRED and name == "controller":
            missing = [k for k in allowed if k not in values
                       and keys[f"{name}.{k}"].default is REQUIRED]
            raise ConfigError(
                f"{name}.{key}: missing; {', '.join(f'{name}.{k}' for k in missing)} "
                f"{'have' if len(missing) > 1 else 'has'} no default for plant.type "
                f"{plant.name!r} (the scale is the plant's): give "
                f"{'them' if len(missing) > 1 else 'it'} in the config, or declare "
                f"{'them' if len(missing) > 1 else 'it'} in the plant's defaults['controller']"
            )
        if default is REQUIRED:
            kind = raw.get("kind", "?") if name == "nominal" else "?"
            raise ConfigError(
                f"{name}.{key}: missing; nominal.kind {describe(kind)} for plant.type "
                f"{plant.name!r} needs {', '.join(allowed[1:])}"
            )
        out[key] = list(default) if isinstance(default, (list, tuple)) else default
    return Section(out)


def _owner(key: str, raw: Mapping) -> str:
    """' (a key of controller.law 'rfpt', not of the selected 'rotation')' for a key that
    belongs to a law or kinematic design other than the selected one, else ''."""
    for what, names, get, default in (("law", law_names, get_law, DEFAULT_LAW),
                                      ("kinematic", kinematic_names, get_kinematic,
                                       DEFAULT_KINEMATIC)):
        for other in names():
            try:
                params = get(other).params
            except Exception:  # an installed declaration that fails to load: not this key's
                continue
            if key in params:
                return (f" (a key of controller.{what} {other!r}, not of the selected "
                        f"{raw.get(what, default)!r})")
    return ""


_NAME = re.compile(r"[A-Za-z0-9._-]+")


def _did_you_mean(key, allowed) -> str:
    """' (did you mean 'Lambda'?)' for a near miss among ``allowed``, else ''."""
    import difflib

    if not isinstance(key, str):
        return ""
    lower = {str(a).lower(): a for a in allowed}
    close = difflib.get_close_matches(key.lower(), list(lower), n=1, cutoff=0.6)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


def from_dict(raw: Mapping | None) -> Config:
    """Validate a nested mapping (as parsed from YAML) into a :class:`Config`."""
    raw = {} if raw is None else raw
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config: got {describe(raw)}; allowed: a mapping of sections")
    allowed = ["name", "description", *SECTIONS, *RESERVED]
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{_key(key)}: unknown key (value {describe(raw[key])})"
                f"{_did_you_mean(key, allowed)}; allowed top-level keys: " + ", ".join(allowed)
            )
    text: dict[str, str] = {"name": "config", "description": ""}
    for key in ("name", "description"):
        if key in raw:
            value = raw[key]
            if value is None and key == "description":
                value = ""
            if not isinstance(value, (str, int, float)) or isinstance(value, bool):
                raise ConfigError(f"{key}: got {describe(value)}; allowed: a string")
            text[key] = str(value) if not isinstance(value, int) or value.bit_length() < 64 \
                else describe(value)
    name = text["name"]
    if not _NAME.fullmatch(name) or name in (".", "..") or len(name) > MAX_NAME:
        raise ConfigError(
            f"name: got {describe(name)}; allowed: 1 to {MAX_NAME} letters, digits, '.', '_' "
            "and '-', not '.' or '..' (it names the results directory; without a name: it "
            "is the config file's name)"
        )
    sections = {name: _section_mapping(name, raw.get(name)) for name in SECTIONS}
    plant = _resolve_plant(sections["plant"])
    if "name" not in raw and _NAME.fullmatch(plant.name) and len(plant.name) <= MAX_NAME:
        text["name"] = plant.name  # a config without a name is titled by its plant type
    if not isinstance(sections["plant"].get("type", ""), str):
        sections["plant"] = {**sections["plant"], "type": plant.name}
    kind = _resolve_kind(plant, sections["nominal"])
    if not isinstance(sections["nominal"].get("kind", ""), str):
        sections["nominal"] = {**sections["nominal"], "kind": kind.name}
    controller = dict(sections["controller"])
    law = _resolve_declaration(controller, "law", DEFAULT_LAW, Law, get_law, law_names,
                               "fpijax.laws")
    kinematic = _resolve_declaration(controller, "kinematic", DEFAULT_KINEMATIC, Kinematic,
                                     get_kinematic, kinematic_names, "fpijax.kinematics")
    sections["controller"] = controller
    if not kinematic.lambda_list and isinstance(controller.get("Lambda"), (list, tuple)):
        raise ConfigError(
            f"controller.Lambda: got {describe(controller['Lambda'])}; allowed: one number "
            f"under controller.kinematic {kinematic.name!r} (a list of r + 1 poles is "
            "backstepping's)"
        )
    model = _resolve_model(plant, sections["model"])
    if "type" in sections["model"] and not isinstance(sections["model"]["type"], str):
        sections["model"] = {**sections["model"], "type": model.name}
    keys = schema(plant, kind, law, kinematic, model)
    built = {name: _build_section(name, sections[name], keys, model if name == "model" else plant)
             for name in SECTIONS}
    reserved = {}
    for section in RESERVED:
        if raw.get(section) is not None:
            if not isinstance(raw[section], Mapping):
                raise ConfigError(f"{section}: got {describe(raw[section])}; allowed: a mapping")
            reserved[section] = _plain(raw[section])
    config = Config(**text, **built, **reserved, keys=keys)
    check_consistency(config)
    return config


# --------------------------------------------------------------------------------------
# Cross-key rules, for the config and for every grid point.
# --------------------------------------------------------------------------------------


def _cross_problem(dt: float, t_end: float, t_skip: float, t: str) -> tuple[str, str] | None:
    """(key, what is wrong) for the first cross-key rule that (dt, t_end, t_skip) break."""
    if not dt <= t_end:
        return "simulation.dt", (
            f"got {dt!r}; allowed: a number > 0 and <= simulation.t_end ({t_end!r} {t})"
        )
    cycles = t_end / dt
    if not round(cycles) <= MAX_CYCLES:
        return "simulation.t_end", (
            f"t_end / dt = {t_end!r} / {dt!r} = {cycles:.3g} cycles; allowed: at most "
            f"{MAX_CYCLES:.0e} cycles: a larger simulation.dt or a shorter simulation.t_end"
        )
    last = (round(cycles) - 1) * dt
    if not t_skip <= last:
        return "simulation.t_skip", (
            f"got {t_skip!r}; allowed: a number >= 0 and <= the last cycle's time "
            f"{last!r} {t} (< simulation.t_end {t_end!r}): summaries must cover a cycle"
        )
    return None


def check_consistency(config: Config, where: str = "") -> None:
    """Cross-key rules (raise ConfigError); ``where`` names the grid point, if any."""
    sim = config.simulation
    found = _cross_problem(sim.dt, sim.t_end, sim.t_skip, config.plant_type.unit("t"))
    if found:
        key, problem = found
        raise ConfigError(f"{key}{where}: {problem}")


def _point_label(values: Mapping[str, Any]) -> str:
    parts = []
    for key, value in values.items():
        v = value.item() if hasattr(value, "item") and not isinstance(value, list) else value
        parts.append(f"{_key(key)}={v:.6g}" if _is_number(v) else f"{_key(key)}={describe(v)}")
    return clip(", ".join(parts), 300)


def _point_value(spec: KeySpec, value: Any) -> Any:
    if hasattr(value, "item") and not isinstance(value, (list, tuple)):
        value = value.item()  # NumPy scalars
    if spec.kind == "bool" and _is_number(value) and value in (0, 1):
        return bool(value)
    return value


def check_point(config: Config, values: Mapping[str, Any], where: str | None = None) -> None:
    """Validate one grid point: ``values`` maps dotted keys to the point's values.

    Each value must be what its key accepts (its type and range: integer keys take whole
    numbers in range, a boolean key 0/1 or true/false), and the cross-key rules must hold
    with these values put into ``config`` (dt <= t_end, at most MAX_CYCLES cycles, t_skip at
    most the last cycle's time). ConfigError names the point: ``grid point plant.m2=2,
    simulation.t_skip=12: simulation.t_skip: got 12.0; allowed: ...``.
    """
    label = where if where is not None else _point_label(values)
    prefix = f"grid point {label}: "
    sim = dict(config.simulation)
    for key, value in values.items():
        spec = field_of(key, config) if isinstance(key, str) else None
        if spec is None:
            raise ConfigError(
                f"{prefix}{_key(key)}: unknown key for plant.type {config.plant['type']!r}"
            )
        try:
            checked = coerce(spec, _point_value(spec, value))
        except ConfigError as exc:
            raise ConfigError(prefix + str(exc)) from None
        if key.startswith("simulation."):
            sim[key.split(".", 1)[1]] = checked
    found = _cross_problem(sim["dt"], sim["t_end"], sim["t_skip"], config.plant_type.unit("t"))
    if found:
        raise ConfigError(f"{prefix}{found[0]}: {found[1]}")


def check_points(config: Config, values: Mapping[str, Any]) -> None:
    """:func:`check_point` for every point of flat, equally long value arrays (one per
    dotted key; a scalar applies to every point), vectorized with NumPy: the first point
    that breaks a rule is refused by name. Give it ``Grid.flat_values()``, or each axis's
    values alone where no cross-key rule links the axes."""
    import numpy as np

    if not values:
        return
    arrays = {}
    for key, value in values.items():
        spec = field_of(key, config) if isinstance(key, str) else None
        if spec is None:
            raise ConfigError(f"{_key(key)}: unknown key for plant.type {config.plant['type']!r}")
        try:
            arrays[key] = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            check_point(config, {key: value})  # a non-numeric value: refused by name
            raise ConfigError(f"{_key(key)}: got {describe(value)}; allowed: numbers") from None
    size = max(a.size for a in arrays.values())
    for key, a in arrays.items():
        if a.size not in (1, size):
            raise ConfigError(f"check_points: {key} has {a.size} values, others {size}")
    bad = np.zeros(size, dtype=bool)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for key, a in arrays.items():
            spec = field_of(key, config)
            wrong = ~np.isfinite(a)
            if spec.kind == "bool":
                wrong |= (a != 0) & (a != 1)
            elif spec.kind == "str":
                wrong |= True
            else:
                if spec.kind == "int":
                    wrong |= a != np.round(a)
                span = spec.span
                if span is not None:
                    low_ok = a > span.low if span.open_low else a >= span.low
                    wrong |= ~(low_ok & (a <= span.high))
                else:  # a check without a range: ask it once per distinct value
                    for v in np.unique(a[np.isfinite(a)]):
                        if spec.check(float(v)):
                            wrong |= a == v
            bad |= np.broadcast_to(wrong, (size,))
        sim = config.simulation

        def column(name):
            return arrays.get(f"simulation.{name}", np.asarray([float(sim[name])]))

        dt, t_end, t_skip = column("dt"), column("t_end"), column("t_skip")
        cycles = np.round(t_end / dt)
        cross = ~(dt <= t_end) | ~(cycles <= MAX_CYCLES) | ~(t_skip <= (cycles - 1) * dt)
        bad |= np.broadcast_to(cross, (size,))
    for i in np.flatnonzero(bad)[:100]:
        point = {k: a[i if a.size > 1 else 0] for k, a in arrays.items()}
        check_point(config, point)  # raises, naming the point
    if bad.any():  # a mask without a reason (should not happen): refuse all the same
        i = int(np.flatnonzero(bad)[0])
        point = {k: a[i if a.size > 1 else 0] for k, a in arrays.items()}
        raise ConfigError(f"grid point {_point_label(point)}: refused")


# --------------------------------------------------------------------------------------
# Resource estimates (no JAX): what a run or sweep will hold in memory and write to disk.
# --------------------------------------------------------------------------------------

_FLOAT_BYTES = 8
# A run's traces live on the device, in the host copy and in the npz buffer while saving.
_TRACE_COPIES = 3
# A sweep's per-point values: chunk outputs, the merged arrays, the floor points, the files.
_POINT_COPIES = 4


def trace_values_per_cycle(config: Config) -> int:
    """Float64 values one run traces per cycle: one per trace name, m for the m-vector
    signals (error, force, r_*, sigma_*, phi) of a plant with m > 1."""
    plant = config.plant_type
    return sum(plant.inputs if n in SIGNAL_TRACES else 1 for n in trace_names(plant))


def trace_bytes(config: Config) -> int:
    """Bytes of one run's traces: cycles × values per cycle × 8."""
    return config.n_cycles * trace_values_per_cycle(config) * _FLOAT_BYTES


def _axes_keys(config: Config) -> int:
    sweep = config.sweep or {}
    keys = 0
    for spec in sweep.values():
        keys += len(spec["keys"]) if isinstance(spec, Mapping) and isinstance(
            spec.get("keys"), list) else 1
    return keys


def estimate_memory(config: Config, points: int = 1, traces: bool = True) -> int:
    """Peak bytes of memory that ``points`` closed loops of ``config`` need, traced or not.

    Traces: per traced point, cycles × :func:`trace_values_per_cycle` × 8 bytes, held three
    times (device buffers, host copy, the npz buffer while saving). Summaries: per point,
    the result names and the swept keys' values, 8 bytes each, held four times. The
    compiled program and the batch working set are not counted (tens of MB).
    """
    points = max(int(points), 0)
    per_point = (len(RESULT_NAMES) + _axes_keys(config)) * _FLOAT_BYTES * _POINT_COPIES
    total = points * per_point
    if traces:
        total += points * trace_bytes(config) * _TRACE_COPIES
    return total


def estimate_disk(config: Config, points: int = 1, traces: bool = True) -> int:
    """Bytes that the results of ``points`` closed loops write: traces.npz per traced
    point; per point the summary values in summary.npz, summary.csv (~25 characters a
    value) and the resumable chunk store."""
    points = max(int(points), 0)
    values = len(RESULT_NAMES) + _axes_keys(config)
    total = points * values * (_FLOAT_BYTES * 2 + 25)
    if traces:
        total += points * trace_bytes(config)
    return total


def available_memory() -> int | None:
    """Bytes of memory available to this process now: MemAvailable, capped by a cgroup
    limit (containers, SLURM jobs); None where neither is known."""
    found = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    for limit, used in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
         "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            cap = Path(limit).read_text().strip()
            if cap != "max" and int(cap) < 1 << 60:
                found.append(int(cap) - int(Path(used).read_text().strip()))
        except (OSError, ValueError):
            pass
    if not found:
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            return None
    return max(min(found), 0)


def available_disk(path: str | Path) -> int | None:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def size_text(n: float) -> str:
    """Bytes in words: '512 B', '3.2 GiB', '1.1e+04 TiB'."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB" if n < 1e4 else f"{n:.2g} TiB"


def check_resources(
    config: Config,
    points: int = 1,
    traces: bool = True,
    out: str | Path | None = None,
    memory: int | None = None,
    disk: int | None = None,
    hint: str = "",
) -> None:
    """Refuse (ConfigError) what would not fit: :func:`estimate_memory` against ``memory``
    (default :func:`available_memory`), and with ``out`` :func:`estimate_disk` against
    ``disk`` (default the free space where ``out`` goes). Call it before computing.
    ``hint`` adds the command's own remedy (e.g. "pass --no-traces")."""
    memory = available_memory() if memory is None else memory
    need = estimate_memory(config, points, traces)
    n = config.n_cycles
    what = f"{points} point(s) x {n} cycles" + (
        f" x {trace_values_per_cycle(config)} traced values x 8 bytes"
        f" (x{_TRACE_COPIES}: device, host and file buffer)"
        if traces
        else ""
    )
    shorter = "a shorter simulation.t_end or a larger simulation.dt" + (
        ", or no traces (a sweep keeps summaries only)" if traces else ""
    ) + (", or fewer grid points" if points > 1 else "")
    if memory is not None and need > memory:
        raise ConfigError(
            f"resources: {what} need about {size_text(need)} of memory, but "
            f"{size_text(memory)} are available; use {hint or shorter}, or a machine with "
            "more memory"
        )
    if out is not None:
        disk = available_disk(out) if disk is None else disk
        writes = estimate_disk(config, points, traces)
        if disk is not None and writes > disk:
            raise ConfigError(
                f"resources: {points} point(s) x {n} cycles write about {size_text(writes)} "
                f"to {clip(str(out), 200)}, but {size_text(disk)} are free there; use "
                f"{hint or shorter}, or an --out with more free space"
            )


# --------------------------------------------------------------------------------------
# Loading.
# --------------------------------------------------------------------------------------


def _set_dotted(raw: dict, key: str, value: Any) -> None:
    if not isinstance(key, str):
        raise ConfigError(f"{describe(key)}: allowed: a dotted key like 'plant.m2'")
    if "." not in key:
        raw[key] = value
        return
    # `sweep.plant.m2={...}` sets one sweep axis: reserved sections take dotted names.
    section, name = key.split(".", 1)
    if not section or not name or ("." in name and section not in RESERVED):
        raise ConfigError(f"{_key(key)}: got {describe(value)}; allowed: a key like 'plant.m2'")
    if section not in SECTIONS and section not in RESERVED:
        raise ConfigError(
            f"{_key(key)}: unknown section '{_key(section)}'"
            f"{_did_you_mean(section, [*SECTIONS, *RESERVED])}; allowed sections: "
            + ", ".join([*SECTIONS, *RESERVED])
        )
    node = raw.setdefault(section, {})
    if node is None:
        node = raw[section] = {}
    if not isinstance(node, dict):
        raise ConfigError(f"{section}: got {describe(node)}; allowed: a mapping")
    node[name] = value


def parse_set(assignments: list[str] | None) -> dict[str, Any]:
    """``["plant.m2=1.5", ...]`` → ``{"plant.m2": 1.5}``; values parse as YAML scalars."""
    out: dict[str, Any] = {}
    for item in assignments or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(
                f"--set: got {describe(item)}; allowed: dotted.key=value, e.g. plant.m2=1.5"
            )
        out[key] = parse_yaml(text, f"--set {_key(key)}") if text.strip() else None
    return out


def normalize_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Python keyword overrides: ``plant__m2=1.5`` and ``{"plant.m2": 1.5}`` both work."""
    return {k.replace("__", "."): v for k, v in overrides.items()}


def _read_bytes(path: Path) -> bytes:
    """At most MAX_BYTES + 1 bytes of ``path``; never blocks on a FIFO without a writer."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(mode):  # checked on the open file: no swap after a stat() races it
            raise ConfigError(
                f"{clip(str(path), 200)}: is {file_kind(mode)}, not a config file; give "
                "a YAML file"
            )
        chunks, size = [], 0
        while size <= MAX_BYTES:
            chunk = os.read(fd, MAX_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_raw(path: str | Path) -> dict:
    """Read a YAML file into a mapping, with clear errors for missing or malformed files."""
    path = Path(path)
    where = clip(str(path), 200)
    try:
        data = _read_bytes(path)
    except OSError as exc:
        raise ConfigError(
            f"{where}: cannot read the config file ({exc.strerror or exc})"
        ) from None
    try:
        raw = loads(decode(data))
    except YamlError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: got {describe(raw)}; allowed: a mapping of sections")
    raw.setdefault("name", path.stem)
    return raw


def _resolved_raw(config: Config, overrides: Mapping[str, Any]) -> dict:
    """A resolved config as a raw mapping. Where the overrides change ``plant.type``, only
    name, description and the reserved sections carry over: the old type's resolved
    defaults must not stick to the new type."""
    new_type = overrides.get("plant.type", config.plant["type"])
    raw = config.to_dict()
    if new_type != config.plant["type"]:
        raw = {k: v for k, v in raw.items() if k not in SECTIONS}
        return raw
    if overrides.get("model.type", raw["model"]["type"]) != raw["model"]["type"]:
        raw["model"] = {}  # the old model type's resolved values must not stick to the new
    # A law or kinematic design of its own: the old one's keys go with it.
    for key, decl in (("law", config.law), ("kinematic", config.kinematic)):
        new = overrides.get(f"controller.{key}", decl.name)
        if getattr(new, "name", new) != decl.name:
            for name in decl.params:
                raw["controller"].pop(name, None)
    return raw


def load_config(
    source: str | Path | Mapping | Config | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Resolve a config from a YAML path, a mapping or a Config, then apply dotted overrides.

    A file's ``name`` defaults to the file's stem (``sweeps/m2.yaml`` → ``m2``). The defaults
    of every section follow ``plant.type``, whether the file or an override sets it.
    """
    overrides = dict(overrides or {})
    if isinstance(source, Config):
        raw = _resolved_raw(source, overrides)
    elif isinstance(source, Mapping):
        raw = _plain(source)
    elif source is None:
        raw = {}
    elif isinstance(source, (str, os.PathLike)):
        raw = read_raw(source)
    else:
        raise ConfigError(
            f"config: got {describe(source)}; allowed: a YAML file path, a mapping of "
            "sections, a Config or None"
        )
    for key, value in overrides.items():
        _set_dotted(raw, key, value)
    return from_dict(raw)


def refuse_unknown_keys(section: str, raw: Mapping, allowed) -> None:
    """Raise ConfigError naming the first key of ``raw`` not in ``allowed``."""
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{section}.{_key(key)}: unknown key (value {describe(raw[key])})"
                f"{_did_you_mean(key, allowed)}; allowed keys in '{section}': "
                + ", ".join(allowed)
            )


def field_of(key: str, config: Config) -> KeySpec | None:
    """The KeySpec of a dotted key such as ``plant.m2`` in ``config``'s schema (None if
    unknown)."""
    return config.keys.get(key) if isinstance(key, str) else None


def check_value(key: str, value: Any, config: Config) -> Any:
    """Validate one value for a dotted key, as the config would (raises ConfigError)."""
    spec = field_of(key, config)
    if spec is None:
        raise ConfigError(f"{_key(key)}: unknown key for plant.type {config.plant['type']!r}")
    return coerce(spec, value)


def _default_text(value) -> str:
    if isinstance(value, float) and len(repr(value)) > 10:
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    return repr(value)


def describe_keys(plant_type: str | None = None) -> str:
    """A table of every key: its default, unit, allowed range and meaning (for ``fpijax
    keys``); the nominal kinds other than the plant's own follow with their keys."""
    plant = _resolve_plant({"type": plant_type or DEFAULT_PLANT})
    kind = plant.defaults.get("nominal", {}).get("kind", "vdp")
    keys = schema(plant, kind)
    rows = [(k, _default_text(s.default), s.unit, s.allowed, s.doc) for k, s in keys.items()]
    others = [k for k in nominal_kinds() if k != kind]
    extra = []
    for other in others:
        for k, s in schema(plant, other).items():
            if k.startswith("nominal.") and k != "nominal.kind":
                extra.append((other, (k, _default_text(s.default), s.unit, s.allowed, s.doc)))
    for key, names, get in (("law", law_names, get_law),
                            ("kinematic", kinematic_names, get_kinematic)):
        selected = keys[f"controller.{key}"].default
        for other in names():
            if other == selected:
                continue
            decl = get(other)
            spec_of = schema(plant, kind, **{key: decl})
            others.append(f"controller.{key}: {other}")
            for name in decl.params:
                s = spec_of[f"controller.{name}"]
                extra.append((others[-1], (s.key, _default_text(s.default), s.unit, s.allowed,
                                           s.doc)))
    every = rows + [r for _, r in extra]
    w = [max(len(r[i]) for r in every) for i in range(4)]
    w[1], w[3] = min(w[1], 14), min(w[3], 34)

    def line(r):
        return f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}"

    lines = [f"plant.type {plant.name!r}: {plant.doc}"]
    lines.append(line(("key", "default", "unit", "allowed", "meaning")))
    lines += [line(r) for r in rows]
    lines.append(
        f"t_end / dt is at most {MAX_CYCLES:.0e} cycles; t_skip at most the last cycle's time"
    )
    for other in others:
        lines.append(f"with {other}" if ":" in other else f"with nominal.kind: {other}")
        lines += [line(r) for o, r in extra if o == other]
    lines.append(
        f"(other plant types: {', '.join(t for t in plant_types() if t != plant.name)}: "
        "fpijax keys --plant TYPE)"
    )
    return "\n".join(lines)

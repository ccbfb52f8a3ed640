"""YAML configuration → a validated :class:`Config`, before any computation.

The schema is generated from the declarations: the plant type's parameters (default, unit,
range), its state names (``initial.*``), its per-plant defaults of the other sections, the
nominal kind's keys, and the common controller and simulation keys below. Every key is
spelled as in SPEC.md (``plant.m2``, ``controller.D_q``, ...). A key left out takes its
default, so a config holding only ``name: x`` is the paper preset. Anything unknown,
mistyped or non-physical raises :class:`ConfigError`, whose message names the key, the value
and what is allowed.

This module imports no JAX, so ``fpijax check``, ``fpijax keys`` and ``--help`` stay fast.

Choice: hand-written validation rather than pydantic. The schema changes with ``plant.type``
and ``nominal.kind`` (resolved first, from the raw mapping), and every refusal must read
"key: got value; allowed: ..." with the range from the declaration; pydantic's generated
messages would have to be caught and rewritten one by one, for a few dozen lines saved.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fpijax._nominal import KINDS
from fpijax._plant import Plant, get_plant, plant_types, register
from fpijax.laws import LAW_NAMES


class ConfigError(ValueError):
    """A configuration that fpijax refuses. The CLI prints it and exits with code 2."""


# --------------------------------------------------------------------------------------
# YAML loading.  PyYAML follows YAML 1.1, in which `1e-4` and `1.0e12` are *strings*.
# Control researchers write exponents like that all the time, so we resolve floats the
# YAML 1.2 way (any decimal or exponent literal is a float).
# --------------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    pass


_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def parse_yaml(text: str) -> Any:
    """Parse YAML text with YAML 1.2 float literals (``1e-4`` is a float)."""
    return yaml.load(text, Loader=_Loader)


# --------------------------------------------------------------------------------------
# Keys.  A KeySpec says what one dotted key accepts; the schema of a config is a dict of
# them, generated from the plant type and the nominal kind.
# --------------------------------------------------------------------------------------

# Value kinds: "float", "int", "bool", "str", "optional" (a number or null), and
# "vector" (one number, or a list of ``length`` numbers).
Check = Callable[[Any], "str | None"]


def _any(x):
    return None


def _positive(x):
    return None if x > 0 else "a number > 0"


def _nonneg(x):
    return None if x >= 0 else "a number >= 0"


def _fraction(x):
    return None if 0 <= x <= 1 else "a number in [0, 1]"


def _choice(*allowed: str) -> Check:
    text = "one of " + ", ".join(repr(a) for a in allowed)
    return lambda x: None if x in allowed else text


def _int_range(lo: int, hi: int) -> Check:
    return lambda x: None if lo <= x <= hi else f"an integer in [{lo}, {hi}]"


_CHECKS = {"positive": _positive, "nonnegative": _nonneg}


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


# Common keys with their SPEC defaults; the plant type may override the defaults.
_CONTROLLER = (
    ("Lambda", 20.0, "vector", _positive, "1/{t}", "backstepping pole Λ, or a list of r + 1"),
    ("adaptive", True, "bool", _any, "", "apply the adaptive law"),
    ("start", 1, "int", _int_range(0, 10**12), "cycles", "first adaptive cycle"),
    ("lam", 0.5, "float", _fraction, "", "fraction λ of the full rotation angle"),
    ("D", 1.0e4, "float", _positive, "{r}", "augmentation norm for r (and σ_d)"),
    ("D_q", 1.0e3, "float", _positive, "{u}", "augmentation norm for Q in σ_q"),
    ("response", "average", "str", _choice("average", "start"), "",
     "'average': cycle average of y^(r); 'start': y^(r)(s_n, Q_n)"),
    ("law", "rotation", "str", _choice(*LAW_NAMES), "", "adaptive law: rotation or rfpt"),
    ("rfpt_K", -1.0e4, "float", _any, "{r}", "RFPT offset K"),
    ("rfpt_B", 1.0, "float", _any, "", "RFPT gain B"),
    ("rfpt_A", 5.0e-5, "float", _any, "1/({r})", "RFPT sensitivity A"),
)
_SIMULATION = (
    ("dt", 1.0e-3, "float", _positive, "{t}", "control cycle τ"),
    ("t_end", 10.0, "float", _positive, "{t}", "horizon"),
    ("substeps", 4, "int", _int_range(1, 1000), "", "RK4 substeps per cycle"),
    ("t_skip", 0.0, "float", _nonneg, "{t}", "summaries cover cycles with t_n >= t_skip"),
    ("error_limit", 1.0, "float", _positive, "{y}", "max |e0| above this is divergence"),
)
SECTIONS = ("plant", "model", "nominal", "controller", "simulation", "initial")
# Sections owned by other commands: `run` carries them along without reading them.
RESERVED = ("sweep", "identify", "gsa")
DEFAULT_PLANT = "two_mass"


def _units(plant: Plant) -> dict[str, str]:
    y, u, t = plant.unit("y"), plant.unit("u"), plant.unit("t")
    r = f"{y}/{t}^{plant.order}" if y else ""
    return {"y": y, "u": u, "t": t, "r": r}


def _param_check(param) -> Check:
    return param.problem


def schema(plant: Plant, nominal_kind: str) -> dict[str, KeySpec]:
    """Every key of a config of this plant type and nominal kind, with its default."""
    out: dict[str, KeySpec] = {}
    units = _units(plant)
    out["plant.type"] = KeySpec(
        "plant.type", plant.name, "str", _choice(*plant_types()), "", "plant type"
    )
    for section in ("plant", "model"):
        for name, param in plant.params.items():
            if section == "model" and param.plant_only:
                continue
            out[f"{section}.{name}"] = KeySpec(
                f"{section}.{name}", param.default, "float", _param_check(param), param.unit,
                param.doc + (" (exact plant only)" if param.plant_only else ""),
            )
    kind = KINDS[nominal_kind]
    given = dict(plant.defaults.get("nominal", {}))
    own = given.pop("kind", None) == nominal_kind
    defaults = {**kind.defaults, **(given if own else {})}
    out["nominal.kind"] = KeySpec(
        "nominal.kind", plant.defaults.get("nominal", {}).get("kind", "vdp"), "str",
        _choice(*KINDS), "", "nominal trajectory: vdp, sine or approach",
    )
    nominal_units = kind.units(units["y"], units["t"])
    m = plant.inputs if kind.vector_keys else 1
    for key in kind.keys:
        out[f"nominal.{key}"] = KeySpec(
            f"nominal.{key}", defaults.get(key, REQUIRED), "vector" if m > 1 else "float",
            _CHECKS.get(kind.checks.get(key), _any), nominal_units[key], f"{nominal_kind} {key}",
            m,
        )
    for section, table in (("controller", _CONTROLLER), ("simulation", _SIMULATION)):
        overrides = plant.defaults.get(section, {})
        for name, default, kind_, check, unit, doc in table:
            length = plant.order + 1 if name == "Lambda" else 1
            out[f"{section}.{name}"] = KeySpec(
                f"{section}.{name}", overrides.get(name, default), kind_, check,
                unit.format(**units), doc, length,
            )
    for state in plant.states:
        out[f"initial.{state}"] = KeySpec(
            f"initial.{state}", None, "optional", _any, plant.unit(state),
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
    def nominal_kind(self):
        return KINDS[self.nominal["kind"]]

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


def _plain(obj):
    if isinstance(obj, Mapping):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


# --------------------------------------------------------------------------------------
# Building and validating.
# --------------------------------------------------------------------------------------


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 200 else text[:200] + f"... ({len(text)} characters)"


def coerce(spec: KeySpec, value: Any) -> Any:
    """Check one value's type and range against ``spec``; return it in canonical form."""
    key = spec.key

    def refuse(allowed):
        raise ConfigError(f"{key}: got {_describe(value)}; allowed: {allowed}")

    def number(v, what="a number"):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            refuse(what)
        try:
            v = float(v)
        except OverflowError:
            refuse(f"a finite {what.removeprefix('a ')}")
        if not math.isfinite(v):
            refuse(f"a finite {what.removeprefix('a ')}")
        return v

    if spec.kind == "bool":
        if not isinstance(value, bool):
            refuse("true or false")
        return value
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and math.isfinite(value) and value.is_integer():
                value = int(value)
            else:
                refuse("an integer")
        problem = spec.check(value)
        if problem:
            refuse(problem)
        return value
    if spec.kind == "str":
        if not isinstance(value, str):
            refuse("a string")
        problem = spec.check(value)
        if problem:
            refuse(problem)
        return value
    if spec.kind == "optional":
        return None if value is None else number(value, "a number or null")
    if spec.kind == "vector":
        one = spec.check(1.0) is None and spec.check(-1.0) is not None
        what = f"one number{' > 0' if one else ''}, or a list of {spec.length}"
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
    v = number(value)
    problem = spec.check(v)
    if problem:
        refuse(problem)
    return v


def _section_mapping(name: str, raw: Any) -> Mapping:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{name}: got {_describe(raw)}; allowed: a mapping of keys to values")
    return raw


def _resolve_plant(raw_plant: Mapping) -> Plant:
    name = raw_plant.get("type", DEFAULT_PLANT)
    if isinstance(name, Plant):  # the Python API may pass a declaration itself
        try:
            return register(name)
        except ValueError as exc:
            raise ConfigError(f"plant.type: {exc}") from None
    if not isinstance(name, str):
        raise ConfigError(f"plant.type: got {_describe(name)}; allowed: a string naming a plant")
    try:
        return get_plant(name)
    except KeyError:
        raise ConfigError(
            f"plant.type: got {_describe(name)}; allowed: one of "
            + ", ".join(repr(t) for t in plant_types())
            + " (installed packages add plants under the entry-point group 'fpijax.plants')"
        ) from None


def _resolve_kind(plant: Plant, raw_nominal: Mapping) -> str:
    kind = raw_nominal.get("kind", plant.defaults.get("nominal", {}).get("kind", "vdp"))
    if kind not in KINDS:
        raise ConfigError(
            f"nominal.kind: got {_describe(kind)}; allowed: one of "
            + ", ".join(repr(k) for k in KINDS)
        )
    return kind


def _build_section(name: str, raw: Mapping, keys: Mapping[str, KeySpec], plant: Plant):
    allowed = [k.split(".", 1)[1] for k in keys if k.startswith(name + ".")]
    values = {}
    for key, value in raw.items():
        dotted = f"{name}.{key}"
        if dotted not in keys:
            if name == "model" and key in plant.params:
                raise ConfigError(
                    f"{dotted}: got {_describe(value)}; the approximate model form of "
                    f"{plant.name} has no {key}: it exists in the exact plant only "
                    f"(plant.{key})"
                )
            raise ConfigError(
                f"{dotted}: unknown key (value {_describe(value)}); allowed keys in "
                f"'{name}' for plant.type {plant.name!r}: {', '.join(allowed)}"
            )
        values[key] = coerce(keys[dotted], value)
    out = {}
    for key in allowed:
        if key in values:
            out[key] = values[key]
            continue
        default = keys[f"{name}.{key}"].default
        if default is REQUIRED:
            kind = raw.get("kind", "?") if name == "nominal" else "?"
            raise ConfigError(
                f"{name}.{key}: missing; nominal.kind {kind!r} for plant.type {plant.name!r} "
                f"needs {', '.join(allowed[1:])}"
            )
        out[key] = list(default) if isinstance(default, (list, tuple)) else default
    return Section(out)


_NAME = re.compile(r"[A-Za-z0-9._-]+")


def from_dict(raw: Mapping | None) -> Config:
    """Validate a nested mapping (as parsed from YAML) into a :class:`Config`."""
    raw = {} if raw is None else raw
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config: got {_describe(raw)}; allowed: a mapping of sections")
    allowed = ["name", "description", *SECTIONS, *RESERVED]
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{key}: unknown key (value {_describe(raw[key])}); allowed top-level keys: "
                + ", ".join(allowed)
            )
    text: dict[str, str] = {"name": "paper", "description": ""}
    for key in ("name", "description"):
        if key in raw:
            value = raw[key]
            if value is None and key == "description":
                value = ""
            if not isinstance(value, (str, int, float)) or isinstance(value, bool):
                raise ConfigError(f"{key}: got {_describe(value)}; allowed: a string")
            text[key] = str(value)
    if not _NAME.fullmatch(text["name"]) or text["name"] in (".", ".."):
        raise ConfigError(
            f"name: got {_describe(text['name'])}; allowed: letters, digits, '.', '_' and '-', "
            "not '.' or '..' (it names the results directory)"
        )
    sections = {name: _section_mapping(name, raw.get(name)) for name in SECTIONS}
    plant = _resolve_plant(sections["plant"])
    if not isinstance(sections["plant"].get("type", ""), str):
        sections["plant"] = {**sections["plant"], "type": plant.name}
    kind = _resolve_kind(plant, sections["nominal"])
    keys = schema(plant, kind)
    built = {name: _build_section(name, sections[name], keys, plant) for name in SECTIONS}
    reserved = {}
    for section in RESERVED:
        if raw.get(section) is not None:
            if not isinstance(raw[section], Mapping):
                raise ConfigError(f"{section}: got {_describe(raw[section])}; allowed: a mapping")
            reserved[section] = _plain(raw[section])
    config = Config(**text, **built, **reserved, keys=keys)
    check_consistency(config)
    return config


def check_consistency(config: Config, where: str = "") -> None:
    """Cross-key rules (raise ConfigError); ``where`` names the grid point, if any."""
    sim = config.simulation
    t = config.plant_type.unit("t")
    if sim.dt > sim.t_end:
        raise ConfigError(
            f"simulation.dt{where}: got {sim.dt!r}; allowed: a number > 0 and <= "
            f"simulation.t_end ({sim.t_end!r} {t})"
        )
    if sim.t_skip >= sim.t_end:
        raise ConfigError(
            f"simulation.t_skip{where}: got {sim.t_skip!r}; allowed: a number >= 0 and < "
            f"simulation.t_end ({sim.t_end!r} {t})"
        )


def _set_dotted(raw: dict, key: str, value: Any) -> None:
    if "." not in key:
        raw[key] = value
        return
    # `sweep.plant.m2={...}` sets one sweep axis: reserved sections take dotted names.
    section, name = key.split(".", 1)
    if not section or not name or ("." in name and section not in RESERVED):
        raise ConfigError(f"{key}: got {_describe(value)}; allowed: a key like 'plant.m2'")
    if section not in SECTIONS and section not in RESERVED:
        raise ConfigError(
            f"{key}: unknown section '{section}'; allowed sections: "
            + ", ".join([*SECTIONS, *RESERVED])
        )
    node = raw.setdefault(section, {})
    if node is None:
        node = raw[section] = {}
    if not isinstance(node, dict):
        raise ConfigError(f"{section}: got {_describe(node)}; allowed: a mapping")
    node[name] = value


def parse_set(assignments: list[str] | None) -> dict[str, Any]:
    """``["plant.m2=1.5", ...]`` → ``{"plant.m2": 1.5}``; values parse as YAML scalars."""
    out: dict[str, Any] = {}
    for item in assignments or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set: got {item!r}; allowed: dotted.key=value, e.g. plant.m2=1.5")
        try:
            out[key] = parse_yaml(text) if text.strip() else None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{key}: could not parse {text!r} as a YAML value ({exc})") from None
    return out


def normalize_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Python keyword overrides: ``plant__m2=1.5`` and ``{"plant.m2": 1.5}`` both work."""
    return {k.replace("__", "."): v for k, v in overrides.items()}


def read_raw(path: str | Path) -> dict:
    """Read a YAML file into a mapping, with clear errors for missing or malformed files."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    try:
        raw = parse_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: got {_describe(raw)}; allowed: a mapping of sections")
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
    else:
        raw = read_raw(source)
    for key, value in overrides.items():
        _set_dotted(raw, key, value)
    return from_dict(raw)


def refuse_unknown_keys(section: str, raw: Mapping, allowed) -> None:
    """Raise ConfigError naming the first key of ``raw`` not in ``allowed``."""
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{section}.{key}: unknown key (value {_describe(raw[key])}); allowed keys in "
                f"'{section}': " + ", ".join(allowed)
            )


def field_of(key: str, config: Config) -> KeySpec | None:
    """The KeySpec of a dotted key such as ``plant.m2`` in ``config``'s schema (None if
    unknown)."""
    return config.keys.get(key)


def check_value(key: str, value: Any, config: Config) -> Any:
    """Validate one value for a dotted key, as the config would (raises ConfigError)."""
    spec = field_of(key, config)
    if spec is None:
        raise ConfigError(f"{key}: unknown key for plant.type {config.plant['type']!r}")
    return coerce(spec, value)


def describe_keys(plant_type: str | None = None) -> str:
    """A table of every key, its default, unit and meaning (for ``fpijax keys``)."""
    plant = _resolve_plant({"type": plant_type or DEFAULT_PLANT})
    kind = plant.defaults.get("nominal", {}).get("kind", "vdp")
    keys = schema(plant, kind)
    rows = [(k, repr(s.default), s.unit, s.doc) for k, s in keys.items()]
    w0 = max(len(r[0]) for r in rows)
    w1 = min(max(len(r[1]) for r in rows), 14)
    w2 = max(len(r[2]) for r in rows)
    lines = [f"plant.type {plant.name!r}: {plant.doc}"]
    lines += [f"{a:<{w0}}  {b:<{w1}}  {c:<{w2}}  {d}" for a, b, c, d in rows]
    others = [k for k in KINDS if k != kind]
    lines.append(
        f"(nominal.kind {', '.join(others)} have their own keys; other plant types: "
        f"{', '.join(t for t in plant_types() if t != plant.name)}: fpijax keys --plant TYPE)"
    )
    return "\n".join(lines)

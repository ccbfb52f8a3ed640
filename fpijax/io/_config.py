"""YAML configuration → frozen dataclasses, with validation before any computation.

This module imports no JAX, so ``fpijax check`` and ``fpijax --help`` stay fast.

Every key is spelled as in SPEC.md (``plant.m2``, ``controller.D_q``, ...). A key left out
takes SPEC's default, so a config holding only ``name: x`` is the paper preset. Anything
unknown, mistyped or non-physical raises :class:`ConfigError`, whose message names the key,
the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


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
# Value checks.  Each returns None when fine, or a phrase saying what is allowed.
# --------------------------------------------------------------------------------------

Check = Callable[[Any], "str | None"]


def _positive(x):
    return None if x > 0 else "a number > 0"


def _nonneg(x):
    return None if x >= 0 else "a number >= 0"


def _finite(x):
    return None


def _unit(x):
    return None if 0 <= x <= 1 else "a number in [0, 1]"


def _at_least_one(x):
    return None if x >= 1 else "an integer >= 1"


def _nonneg_int(x):
    return None if x >= 0 else "an integer >= 0"


def _response(x):
    return None if x in ("average", "start") else "one of 'average', 'start'"


def _param(default, check: Check = _finite, kind: type = float, doc: str = ""):
    return field(default=default, metadata={"check": check, "kind": kind, "doc": doc})


# --------------------------------------------------------------------------------------
# Sections.  Units are SI: m, kg, s, N.
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantConfig:
    """The exact plant (SPEC §1). Friction b1, b2 exists only here."""

    m1: float = _param(1.0, _positive, doc="mass 1 (kg)")
    m2: float = _param(1.0, _positive, doc="mass 2 (kg)")
    k1: float = _param(100.0, _positive, doc="spring 1 tension stiffness (N/m)")
    k2: float = _param(100.0, _positive, doc="spring 2 stiffness (N/m)")
    kc: float = _param(100.0, _positive, doc="spring 1 compression stiffness (N/m)")
    k6: float = _param(1.0e12, _nonneg, doc="spring 1 order-6 hardening (N/m^6)")
    eps: float = _param(1.0e-4, _positive, doc="smoothing width of the min(.,0) kink (m)")
    l1: float = _param(0.1, _nonneg, doc="spring 1 natural length (m)")
    l2: float = _param(0.1, _nonneg, doc="spring 2 natural length (m)")
    b1: float = _param(0.0, _nonneg, doc="viscous friction on spring 1's elongation rate (N s/m)")
    b2: float = _param(0.0, _nonneg, doc="viscous friction of mass 2 against the wall (N s/m)")


@dataclass(frozen=True)
class ModelConfig:
    """The controller's approximate model: the plant's equations without friction."""

    m1: float = _param(1.0, _positive, doc="mass 1 (kg)")
    m2: float = _param(1.0, _positive, doc="mass 2 (kg)")
    k1: float = _param(100.0, _positive, doc="spring 1 tension stiffness (N/m)")
    k2: float = _param(100.0, _positive, doc="spring 2 stiffness (N/m)")
    kc: float = _param(100.0, _positive, doc="spring 1 compression stiffness (N/m)")
    k6: float = _param(1.0e12, _nonneg, doc="spring 1 order-6 hardening (N/m^6)")
    eps: float = _param(1.0e-4, _positive, doc="smoothing width of the min(.,0) kink (m)")
    l1: float = _param(0.1, _nonneg, doc="spring 1 natural length (m)")
    l2: float = _param(0.1, _nonneg, doc="spring 2 natural length (m)")


@dataclass(frozen=True)
class NominalConfig:
    """The van der Pol oscillator behind the nominal trajectory (SPEC §2)."""

    m: float = _param(5.0, _positive, doc="oscillator mass (kg)")
    k: float = _param(500.0, _positive, doc="oscillator stiffness (N/m)")
    a: float = _param(0.01, _positive, doc="amplitude scale of the damping switch (m)")
    mu: float = _param(1.0e5, _nonneg, doc="van der Pol damping gain (N s/m^3)")
    x0: float = _param(1.0e-4, doc="initial displacement (m)")
    v0: float = _param(0.0, doc="initial velocity (m/s)")
    shift: float = _param(0.05, doc="offset added to l2 (m); 0.05 keeps spring 1 stretched")


@dataclass(frozen=True)
class ControllerConfig:
    """Backstepping kinematic block and rotational adaptive deformation (SPEC §3)."""

    Lambda: Any = _param(20.0, _positive, kind=list, doc="common Λ (1/s) or a list of five")
    adaptive: bool = _param(True, kind=bool, doc="apply the rotational deformation")
    start: int = _param(1, _nonneg_int, kind=int, doc="first adaptive cycle")
    lam: float = _param(0.5, _unit, doc="fraction λ of the full rotation angle")
    D: float = _param(1.0e4, _positive, doc="augmentation norm for r (m/s^4)")
    D_q: float = _param(1.0e3, _positive, doc="augmentation norm for Q in σ_q (N)")
    response: str = _param(
        "average",
        _response,
        kind=str,
        doc="'average': cycle average of q2''''; 'start': q2''''(s_n, Q_n)",
    )


@dataclass(frozen=True)
class SimulationConfig:
    """Control cycle and horizon (SPEC §3–§4)."""

    dt: float = _param(1.0e-3, _positive, doc="control cycle τ (s)")
    t_end: float = _param(10.0, _positive, doc="horizon (s)")
    substeps: int = _param(4, _at_least_one, kind=int, doc="RK4 substeps per cycle")
    t_skip: float = _param(0.0, _nonneg, doc="summaries cover cycles with t_n >= t_skip (s)")
    error_limit: float = _param(1.0, _positive, doc="|e0| above this is divergence (m)")


@dataclass(frozen=True)
class InitialConfig:
    """Overrides of SPEC §1's initial state; None keeps the default."""

    q1: float | None = _param(None, kind=type(None), doc="position of mass 1 (m)")
    q2: float | None = _param(None, kind=type(None), doc="position of mass 2 (m)")
    v1: float | None = _param(None, kind=type(None), doc="velocity of mass 1 (m/s)")
    v2: float | None = _param(None, kind=type(None), doc="velocity of mass 2 (m/s)")


SECTIONS: dict[str, type] = {
    "plant": PlantConfig,
    "model": ModelConfig,
    "nominal": NominalConfig,
    "controller": ControllerConfig,
    "simulation": SimulationConfig,
    "initial": InitialConfig,
}
# Sections owned by other commands: `run` carries them along without reading them.
RESERVED = ("sweep", "identify", "gsa")


@dataclass(frozen=True)
class Config:
    """One fully resolved configuration. ``sweep``/``identify``/``gsa`` are raw mappings."""

    name: str = "paper"
    description: str = ""
    plant: PlantConfig = field(default_factory=PlantConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    nominal: NominalConfig = field(default_factory=NominalConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    initial: InitialConfig = field(default_factory=InitialConfig)
    sweep: Mapping | None = None
    identify: Mapping | None = None
    gsa: Mapping | None = None

    @property
    def n_cycles(self) -> int:
        """N = round(t_end / dt)."""
        return int(round(self.simulation.t_end / self.simulation.dt))

    def get(self, key: str) -> Any:
        """Value of a dotted key such as ``plant.m2``."""
        section, _, name = key.partition(".")
        return getattr(getattr(self, section), name)

    def replace(self, updates: Mapping[str, Any]) -> Config:
        """A validated copy with dotted keys replaced (values as Python objects)."""
        raw = self.to_dict()
        for key, value in updates.items():
            _set_dotted(raw, key, value)
        return from_dict(raw)

    def to_dict(self) -> dict:
        """Every key with its value: what ``config.yaml`` holds."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in SECTIONS:
            out[section] = dataclasses.asdict(getattr(self, section))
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
    return repr(value)


def _coerce(key: str, value: Any, kind: type, check: Check) -> Any:
    """Check one value's type and range; return it in canonical form."""

    def refuse(allowed):
        raise ConfigError(f"{key}: got {_describe(value)}; allowed: {allowed}")

    def number(v, what="a number"):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            refuse(what)
        v = float(v)
        if not math.isfinite(v):
            refuse(f"a finite {what.removeprefix('a ')}")
        return v

    if kind is bool:
        if not isinstance(value, bool):
            refuse("true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                refuse("an integer")
        problem = check(value)
        if problem:
            refuse(problem)
        return value
    if kind is str:
        if not isinstance(value, str):
            refuse("a string")
        problem = check(value)
        if problem:
            refuse(problem)
        return value
    if kind is type(None):  # optional float
        if value is None:
            return None
        return number(value, "a number or null")
    if kind is list:  # a number, or a list of five numbers (controller.Lambda)
        if isinstance(value, (list, tuple)):
            if len(value) != 5:
                refuse("one number > 0, or a list of five numbers > 0")
            vals = [number(v, "one number > 0, or a list of five numbers > 0") for v in value]
            for v in vals:
                if check(v):
                    refuse("one number > 0, or a list of five numbers > 0")
            return vals
        v = number(value, "one number > 0, or a list of five numbers > 0")
        if check(v):
            refuse("one number > 0, or a list of five numbers > 0")
        return v
    v = number(value)
    problem = check(v)
    if problem:
        refuse(problem)
    return v


def _build_section(name: str, cls: type, raw: Any):
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{name}: got {_describe(raw)}; allowed: a mapping of keys to values")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in raw.items():
        dotted = f"{name}.{key}"
        if key not in fields:
            if name == "model" and key in ("b1", "b2"):
                raise ConfigError(
                    f"{dotted}: got {_describe(value)}; the approximate model is frictionless "
                    "by definition, so friction exists only as plant.b1 / plant.b2"
                )
            raise ConfigError(
                f"{dotted}: unknown key (value {_describe(value)}); allowed keys in "
                f"'{name}': {', '.join(fields)}"
            )
        meta = fields[key].metadata
        values[key] = _coerce(dotted, value, meta["kind"], meta["check"])
    return cls(**values)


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
    kwargs: dict[str, Any] = {}
    for key in ("name", "description"):
        if key in raw:
            value = raw[key]
            if value is None and key == "description":
                value = ""
            if not isinstance(value, (str, int, float)) or isinstance(value, bool):
                raise ConfigError(f"{key}: got {_describe(value)}; allowed: a string")
            kwargs[key] = str(value)
    if "name" in kwargs and not re.fullmatch(r"[A-Za-z0-9._-]+", kwargs["name"]):
        raise ConfigError(
            f"name: got {kwargs['name']!r}; allowed: letters, digits, '.', '_' and '-' "
            "(it names the results directory)"
        )
    for section, cls in SECTIONS.items():
        kwargs[section] = _build_section(section, cls, raw.get(section))
    for section in RESERVED:
        if raw.get(section) is not None:
            if not isinstance(raw[section], Mapping):
                raise ConfigError(f"{section}: got {_describe(raw[section])}; allowed: a mapping")
            kwargs[section] = _plain(raw[section])
    config = Config(**kwargs)
    _check_consistency(config)
    return config


def _check_consistency(config: Config) -> None:
    sim = config.simulation
    if sim.dt > sim.t_end:
        raise ConfigError(
            f"simulation.dt: got {sim.dt!r}; allowed: a number > 0 and <= simulation.t_end "
            f"({sim.t_end!r})"
        )
    if sim.t_skip >= sim.t_end:
        raise ConfigError(
            f"simulation.t_skip: got {sim.t_skip!r}; allowed: a number >= 0 and < "
            f"simulation.t_end ({sim.t_end!r})"
        )
    if sim.substeps > 1000:
        raise ConfigError(f"simulation.substeps: got {sim.substeps!r}; allowed: 1 to 1000")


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


def load_config(
    source: str | Path | Mapping | Config | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Resolve a config from a YAML path, a mapping or a Config, then apply dotted overrides.

    A file's ``name`` defaults to the file's stem (``sweeps/m2.yaml`` → ``m2``).
    """
    if isinstance(source, Config):
        raw = source.to_dict()
    elif isinstance(source, Mapping):
        raw = _plain(source)
    elif source is None:
        raw = {}
    else:
        raw = read_raw(source)
    for key, value in (overrides or {}).items():
        _set_dotted(raw, key, value)
    return from_dict(raw)


def refuse_unknown_keys(section: str, raw: Mapping, allowed) -> None:
    """Raise ConfigError naming the first key of ``raw`` not in ``allowed``."""
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{section}.{key}: unknown key (value {raw[key]!r}); allowed keys in "
                f"'{section}': " + ", ".join(allowed)
            )


def field_of(key: str) -> dataclasses.Field | None:
    """The dataclass field behind a dotted key such as ``plant.m2`` (None if unknown)."""
    section, _, name = key.partition(".")
    cls = SECTIONS.get(section)
    if cls is None:
        return None
    return next((f for f in dataclasses.fields(cls) if f.name == name), None)


def check_value(key: str, value: Any) -> Any:
    """Validate one value for a dotted key, as the config would (raises ConfigError)."""
    f = field_of(key)
    if f is None:
        raise ConfigError(f"{key}: unknown key")
    return _coerce(key, value, f.metadata["kind"], f.metadata["check"])


def describe_keys() -> str:
    """A table of every key, its default and its meaning (for ``fpijax keys``)."""
    lines = []
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            lines.append(f"{section}.{f.name:<12} {f.default!r:<10} {f.metadata['doc']}")
    return "\n".join(lines)

"""The ``sweep:`` section → named grid axes (no JAX).

Each entry maps an axis to its values::

    sweep:
      plant.m2: {start: 0.5, stop: 2.0, num: 61}             # linear
      plant.kc: {start: 1.0e3, stop: 1.0e5, num: 21, scale: log}
      plant.m1: {values: [0.8, 1.0, 1.25]}                   # explicit
      plant.k1: {relative: [0.5, 2.0], num: 31}              # factors × the base value
      k: {keys: [plant.k1, plant.k2], start: 50, stop: 200, num: 31}   # tied axis

Axes combine as a Cartesian product in the order written (the first varies slowest).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpijax._errors import ConfigError, describe, refuse
from fpijax.config._config import Config
from fpijax.config._points import check_points, check_value, field_of

SWEEPABLE_SECTIONS = ("plant", "model", "nominal", "controller", "simulation")
# These set the number of cycles or the unrolled substeps: they shape the compiled program.
SHAPE_KEYS = ("simulation.dt", "simulation.t_end", "simulation.substeps")
# A boolean key (KeySpec kind "bool", e.g. controller.adaptive) is an axis of explicit
# values, {values: [false, true]}; its coordinates are 0.0 and 1.0.
MAX_AXIS = 10**6  # values on one axis
MAX_POINTS = 10**8  # points of one grid (their summaries alone take ~50 GB)
SPEC_KEYS = {"start", "stop", "num", "scale", "values", "relative", "keys"}


@dataclass(frozen=True)
class Axis:
    """One grid axis. ``values`` are its coordinates (those of its first key); ``key_values``
    gives each tied key's own values (they differ only for relative tied axes)."""

    name: str
    keys: tuple[str, ...]
    values: np.ndarray
    key_values: dict[str, np.ndarray]

    def __hash__(self):
        return hash((self.name, self.keys))


@dataclass(frozen=True)
class Grid:
    """The Cartesian product of its ``axes``, the first varying slowest."""

    axes: tuple[Axis, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.values.size for a in self.axes)

    @property
    def size(self) -> int:
        return int(math.prod(self.shape))

    def flat_values(self) -> dict[str, np.ndarray]:
        """The grid's points, key by key.

        **Returns:**

        Each swept key → its value at every grid point, shape (size,), in C order.
        """
        mesh = np.meshgrid(*[np.arange(n) for n in self.shape], indexing="ij")
        out = {}
        for axis, index in zip(self.axes, mesh):
            for key in axis.keys:
                out[key] = axis.key_values[key][index.ravel()]
        return out



def varied_key(key: Any, config: Config, what: str, kinds=("float", "int", "bool", "vector")):
    """The one check of a key that a sweep, gsa or sensitivity varies: a key of the config's
    schema, in a section that may vary, not shaping the compiled program, of one of ``kinds``.

    **Arguments:**

    - ``key``: the key as given (a dotted key such as ``plant.m2``).
    - ``config``: the configuration whose schema the key must be in.
    - ``what``: where the key was given, for the refusal (``sweep.m2``, ``gsa.keys``, …).
    - ``kinds``: the KeySpec kinds allowed.

    **Returns:**

    The key's KeySpec. Raises ConfigError naming ``what`` otherwise.
    """
    if not isinstance(key, str) or "." not in key:
        raise ConfigError(f"{what}: got key {describe(key)}; allowed: a dotted key like plant.m2")
    if key in SHAPE_KEYS:
        raise ConfigError(
            f"{what}: {key} cannot vary; it sets the shape of the compiled simulation. "
            f"Allowed: numeric keys of {', '.join(SWEEPABLE_SECTIONS)} except "
            + ", ".join(SHAPE_KEYS)
        )
    spec = field_of(key, config)
    if key.split(".")[0] not in SWEEPABLE_SECTIONS or spec is None:
        raise ConfigError(
            f"{what}: unknown key {describe(key)} for plant.type {config.plant['type']!r}; "
            f"allowed: numeric keys of {', '.join(SWEEPABLE_SECTIONS)} (see `fpijax keys`)"
        )
    if spec.kind not in kinds:
        allowed = {
            "float": "continuous numeric",
            "int": "integer",
            "bool": "boolean",
            "vector": "vector",
        }
        raise ConfigError(
            f"{what}: {key} is a {spec.kind} key and cannot vary here; allowed: "
            + ", ".join(allowed[k] for k in kinds)
            + " keys"
        )
    return spec


def _check_key(name: str, key: Any, config: Config) -> str:
    varied_key(key, config, f"sweep.{name}")
    return key


def _number(name, field, value, what="a finite number"):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"sweep.{name}.{field}: got {describe(value)}; allowed: {what}")
    return float(value)


def _num(name, spec) -> int:
    num = spec.get("num")
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_AXIS:
        raise ConfigError(
            f"sweep.{name}.num: got {describe(num)}; allowed: an integer in [1, {MAX_AXIS}]"
        )
    return num


def _spaced(name, lo, hi, num, scale):
    if scale == "log":
        if lo <= 0 or hi <= 0:
            raise ConfigError(
                f"sweep.{name}: got a log range from {lo!r} to {hi!r}; allowed: both ends > 0 "
                "for scale: log"
            )
        return np.geomspace(lo, hi, num)
    return np.linspace(lo, hi, num)


def parse_axis(name: Any, spec: Any, config: Config) -> Axis:
    """One ``sweep:`` entry as an axis, validated against the keys' own ranges.

    **Arguments:**

    - ``name``: the entry's name (its key, or an axis name with ``keys:``).
    - ``spec``: the entry's mapping (module docstring).
    - ``config``: the configuration (a ``relative`` axis multiplies its base value).

    **Returns:**

    An :class:`Axis`. Raises ConfigError naming the entry and the field.
    """
    if not isinstance(spec, Mapping):
        refuse(f"sweep.{name}", spec, "a mapping such as {start: 0.5, stop: 2.0, num: 31}")
    unknown = set(spec) - SPEC_KEYS
    if unknown:
        raise ConfigError(
            f"sweep.{name}: unknown field(s) {sorted(unknown)}; allowed: "
            + ", ".join(sorted(SPEC_KEYS))
        )
    if "keys" in spec:
        keys = spec["keys"]
        if not isinstance(keys, list) or not keys:
            refuse(f"sweep.{name}", keys, "keys: a non-empty list of dotted keys")
        keys = tuple(_check_key(name, k, config) for k in keys)
        if "." in str(name):
            raise ConfigError(f"sweep.{name}: a tied axis needs a plain name (like k), not a key")
    else:
        keys = (_check_key(name, name, config),)
    scale = spec.get("scale", "linear")
    if scale not in ("linear", "log"):
        refuse(f"sweep.{name}.scale", scale, "linear or log")

    if any(field_of(k, config).kind == "bool" for k in keys):
        raw = spec.get("values")
        if (
            set(spec) - {"values", "keys"}
            or not isinstance(raw, list)
            or not raw
            or not all(isinstance(v, bool) for v in raw)
        ):
            refuse(f"sweep.{name}", dict(spec), "values: a list of true/false for a boolean key")
        flags = np.array(raw, dtype=float)
        return Axis(str(name), keys, flags, {k: flags for k in keys})

    forms = [f for f in ("values", "relative", "start") if f in spec]
    if len(forms) != 1:
        refuse(
            f"sweep.{name}",
            dict(spec),
            "exactly one of values: [...], relative: [lo, hi] with num, or start/stop/num",
        )
    form = forms[0]
    if form == "values":
        raw = spec["values"]
        if not isinstance(raw, list) or not raw:
            refuse(f"sweep.{name}.values", raw, "a non-empty list of numbers")
        base = np.array([_number(name, "values", v) for v in raw])
        if len(set(spec) - {"values", "keys"}):
            refuse(f"sweep.{name}", dict(spec), "values: [...] alone (with keys: for a tied axis)")
        key_values = {k: base for k in keys}
    elif form == "relative":
        rel = spec["relative"]
        if not isinstance(rel, list) or len(rel) != 2:
            refuse(f"sweep.{name}.relative", rel, "[low factor, high factor]")
        lo, hi = (_number(name, "relative", v) for v in rel)
        factors = _spaced(name, lo, hi, _num(name, spec), scale)
        key_values = {}
        for k in keys:
            base_value = config.get(k)
            if isinstance(base_value, list):  # a vector key given as a list
                raise ConfigError(f"sweep.{name}: relative needs a single base value for {k}")
            key_values[k] = factors * float(base_value)
    else:
        if "stop" not in spec:
            refuse(f"sweep.{name}", dict(spec), "start, stop and num together")
        lo = _number(name, "start", spec["start"])
        hi = _number(name, "stop", spec["stop"])
        grid = _spaced(name, lo, hi, _num(name, spec), scale)
        key_values = {k: grid for k in keys}

    for k, vals in key_values.items():
        for v in (float(vals.min()), float(vals.max())):
            try:
                check_value(k, int(v) if field_of(k, config).kind == "int" else float(v), config)
            except ConfigError as exc:
                raise ConfigError(
                    f"sweep.{name}: value {describe(v)} out of range for {exc}"
                ) from None
        if field_of(k, config).kind == "int" and not np.all(vals == np.round(vals)):
            raise ConfigError(f"sweep.{name}: {k} takes integers; got {vals.tolist()}")
    return Axis(str(name), keys, key_values[keys[0]], key_values)


def parse_grid(config: Config) -> Grid:
    """The config's ``sweep:`` section as a grid.

    **Arguments:**

    - ``config``: the configuration.

    **Returns:**

    A :class:`Grid`. Raises ConfigError on an empty section, too many points, a value out
    of its key's range, or a key on two axes.
    """
    if _LAST_PARSED[0] is config:  # a Config is immutable: its grid is parsed once
        return _LAST_PARSED[1]
    spec = config.sweep
    if not spec:
        raise ConfigError(
            "sweep: the config has no sweep section (or it is empty); allowed: "
            "a mapping of axes, e.g. plant.m2: {start: 0.5, stop: 2.0, num: 41}"
        )
    axes = tuple(parse_axis(name, value, config) for name, value in spec.items())
    size = math.prod(a.values.size for a in axes)
    if size > MAX_POINTS:
        raise ConfigError(
            f"sweep: {size:.3g} grid points; allowed: at most {MAX_POINTS:.0e} in one sweep "
            "(split the grid into several sweeps, or coarsen its axes)"
        )
    for axis in axes:  # each value in its key's range; t_skip within the horizon, ...
        check_points(config, axis.key_values)
    seen: dict[str, str] = {}
    for axis in axes:
        for key in axis.keys:
            if key in seen:
                raise ConfigError(f"sweep.{axis.name}: {key} is already swept by axis {seen[key]}")
            seen[key] = axis.name
    _LAST_PARSED[:] = [config, Grid(axes)]
    return _LAST_PARSED[1]


# The last config parsed and its grid: the CLI, the resume store and the sweep of one
# config share one parse.
_LAST_PARSED: list = [None, None]

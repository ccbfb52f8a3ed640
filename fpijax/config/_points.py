"""Cross-key rules (dt <= t_end, at most MAX_CYCLES cycles, t_skip within the horizon), for a
config and for grid points (:func:`check_points` is vectorized and names the point).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fpijax._errors import ConfigError, clip, describe, key_text
from fpijax.config._coerce import coerce, is_number
from fpijax.config._config import Config
from fpijax.config._schema import MAX_CYCLES, KeySpec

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
        shown = f"{v:.6g}" if is_number(v) else describe(v)
        parts.append(f"{key_text(key)}={shown}")
    return clip(", ".join(parts), 300)


def _point_value(spec: KeySpec, value: Any) -> Any:
    if hasattr(value, "item") and not isinstance(value, (list, tuple)):
        value = value.item()  # NumPy scalars
    if spec.kind == "bool" and is_number(value) and value in (0, 1):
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
                f"{prefix}{key_text(key)}: unknown key for plant.type {config.plant['type']!r}"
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
            raise ConfigError(
                f"{key_text(key)}: unknown key for plant.type {config.plant['type']!r}"
            )
        try:
            arrays[key] = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            check_point(config, {key: value})  # a non-numeric value: refused by name
            raise ConfigError(f"{key_text(key)}: got {describe(value)}; allowed: numbers") from None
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


def field_of(key: str, config: Config) -> KeySpec | None:
    """The KeySpec of a dotted key such as ``plant.m2`` in ``config``'s schema (None if
    unknown)."""
    return config.keys.get(key) if isinstance(key, str) else None


def check_value(key: str, value: Any, config: Config) -> Any:
    """Validate one value for a dotted key, as the config would (raises ConfigError)."""
    spec = field_of(key, config)
    if spec is None:
        raise ConfigError(f"{key_text(key)}: unknown key for plant.type {config.plant['type']!r}")
    return coerce(spec, value)

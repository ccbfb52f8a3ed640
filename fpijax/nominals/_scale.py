"""A nominal parameter's allowed range for one plant: the declared range, widened to the
plant's own scale.

A nominal is declared once for every plant, so its declared range (``sine.amplitude`` within
±1e4 in the output's unit) cannot know that one plant's output is an angle in rad and
another's a tumour volume in mm³. The range a config is checked against therefore grows
with the plant:

- a key in the output's unit (``{y}``: approach's start and target, sine's amplitude and
  offset) within ±(declared bound) × the plant's output scale: the largest magnitude among
  the plant's own defaults in that unit (its nominal's values and ``simulation.error_limit``),
  at least 1;
- a rate (``rad/{t}``, ``1/{t}``: sine's omega) within ±(declared bound) × the plant's rate
  scale, ``max(1, 1e-3 / dt)`` with dt the plant's default control cycle (a plant sampled
  faster than 1 ms may follow faster sines);
- any other key within its declared range.

The range only ever widens: a value the declaration allows stays allowed for every plant.
"""

from __future__ import annotations

import math

from fpijax._plant import Param, Plant

# The control cycle (time unit) at which the declared rate bounds hold; a plant whose
# default dt is shorter widens them by the factor REFERENCE_DT / dt.
REFERENCE_DT = 1.0e-3
OUTPUT_UNIT = "{y}"
RATE_UNITS = ("rad/{t}", "1/{t}")


def _magnitudes(value) -> list[float]:
    values = value if isinstance(value, (list, tuple)) else [value]
    out = []
    for v in values:
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out.append(abs(float(v)))
    return out


def output_scale(plant: Plant, nominal) -> float:
    """The plant's output scale: the largest |default| it gives in its output unit, at least 1.

    **Arguments:**

    - `plant`: the plant declaration.
    - `nominal`: the :class:`~fpijax.Nominal` being configured (its ``{y}`` keys are read
        from the plant's nominal defaults).

    **Returns:**

    max(1, |v|) over the plant's ``nominal`` defaults for ``nominal``'s keys in ``{y}`` and
    its ``simulation.error_limit`` default (output unit).
    """
    defaults = plant.defaults.get("nominal", {})
    found = [1.0]
    for key, param in nominal.params.items():
        if param.unit == OUTPUT_UNIT and key in defaults:
            found += _magnitudes(defaults[key])
    found += _magnitudes(plant.defaults.get("simulation", {}).get("error_limit", 0.0))
    return max(found)


def rate_scale(plant: Plant) -> float:
    """``max(1, REFERENCE_DT / dt)`` with dt the plant's default control cycle."""
    dt = plant.defaults.get("simulation", {}).get("dt", REFERENCE_DT)
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        return 1.0
    return max(1.0, REFERENCE_DT / dt) if dt > 0 and math.isfinite(dt) else 1.0


def scaled_range(param: Param, plant: Plant, nominal) -> tuple[float, float]:
    """The range a nominal key is checked against for one plant.

    **Arguments:**

    - `param`: the key's declared :class:`~fpijax.Param`.
    - `plant`: the plant declaration.
    - `nominal`: the :class:`~fpijax.Nominal` the key belongs to.

    **Returns:**

    (low, high): the declared range times :func:`output_scale` for a key in the output
    unit, times :func:`rate_scale` for a rate, else the declared range.
    """
    if param.unit == OUTPUT_UNIT:
        factor = output_scale(plant, nominal)
    elif param.unit in RATE_UNITS:
        factor = rate_scale(plant)
    else:
        return param.low, param.high
    # Widen only: a bound of 0 (a positive-only key) stays 0.
    return param.low * factor if param.low < 0 else param.low, (
        param.high * factor if param.high > 0 else param.high
    )

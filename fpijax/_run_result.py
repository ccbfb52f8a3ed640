"""The result of one run (:class:`RunResult`), as :func:`fpijax.run` makes it, and the
summary helpers a sweep shares (:func:`summary_to_python`, :func:`summary_table`).

A core module, so that every layer may hold one: batch makes it, io writes and reads its
directory, plots draws it. It follows the protocol of :mod:`fpijax._result`: ``table``,
``to_dict``, ``units`` and ``to_xarray`` are its own; ``plot`` and ``save`` go through
``draw`` and ``write`` (registered by :mod:`fpijax.plots` and :mod:`fpijax.io`), ``load``
through ``read``. Units and long names come from :mod:`fpijax._units`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._jsonio import json_ready
from fpijax._names import RESULT_NAMES
from fpijax._result import Result, draw, read
from fpijax._units import cf_unit, long_name, summary_unit, trace_long_name, trace_unit


def summary_to_python(summary: Mapping[str, Any]) -> dict[str, Any]:
    """A run's summaries as JSON-ready Python values.

    **Arguments:**

    - `summary`: summary name → a device or NumPy scalar (names outside RESULT_NAMES are
      left out).

    **Returns:**

    name → bool (the flags), int (the overflow counts) or float; ``t_diverged`` is NaN
    unless the run diverged, as in a sweep's arrays.
    """
    out: dict[str, Any] = {}
    for key in (k for k in RESULT_NAMES if k in summary):
        value = np.asarray(summary[key])
        if key in ("diverged", "floor_diverged", "start_failed"):
            out[key] = bool(value)
        elif key in ("overflow", "overflow_q"):
            out[key] = int(value)
        else:
            v = float(value)
            # NaN as the one np.nan object (a load reads null back as it): summaries that
            # hold the same values compare equal, since dict equality checks identity first
            out[key] = np.nan if math.isnan(v) else v
    return out


def format_value(value: Any) -> str:
    """A summary value as the tables print it (floats as ``1.234568e-03``)."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.6e}"
    return str(value)


def summary_table(summary: Mapping[str, Any], plant, indent: str = "  ") -> str:
    """A summary as an aligned text table.

    **Arguments:**

    - `summary`: summary name → value.
    - `plant`: the plant declaration whose units label the values.
    - `indent`: what each line starts with.

    **Returns:**

    ``name  value  unit`` lines (the unit column is empty where dimensionless).
    """
    rows = [(k, format_value(v), summary_unit(k, plant)) for k, v in summary.items()]
    if not rows:
        return ""
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    return "\n".join(f"{indent}{k:<{w0}}  {v:>{w1}}  {u}".rstrip() for k, v, u in rows)


def import_xarray():
    """The xarray module, or an ImportError naming the extra that installs it."""
    try:
        import xarray as xr
    except ImportError:
        raise ImportError('to_xarray needs xarray: pip install "fpijax[xarray]"') from None
    return xr


@dataclass
class RunResult(Result):
    """One run. ``summary`` holds the summaries of docs/method.md (its "What each output
    means"), the two ratios and ``floor_diverged`` (plus ``cycles`` and ``wall_seconds``);
    ``traces`` maps trace names to NumPy arrays of shape (cycles,), or (cycles, m) for a plant
    with m > 1 inputs."""

    config: Any  # a fpijax.Config (core holds no config import)
    summary: dict[str, Any]
    traces: dict[str, np.ndarray] = field(repr=False)

    def plot(self, which: str | None = None):
        """Paper-style figures (drawn by :mod:`fpijax.plots`).

        **Arguments:**

        - `which`: one figure's name (``"tracking"``, ``"metrics"``, ...), or None for all.

        **Returns:**

        A dict name → Figure, or one Figure if ``which`` is given.
        """
        return draw(self, which=which)

    def units(self) -> dict[str, str]:
        """Summary name → unit ('' where dimensionless)."""
        plant = self.config.plant_type
        return {k: summary_unit(k, plant) for k in self.summary}

    def table(self) -> str:
        """The summary as an aligned text table with units."""
        return summary_table(self.summary, self.config.plant_type)

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs the ``xarray`` extra): every trace a data variable
        over the dimension ``t`` (the cycle start times), with a ``component`` dimension
        (the plant's output names) for the m-vector signals of a plant with m > 1; every
        summary a 0-d variable. Each carries CF ``units`` and ``long_name`` attributes."""
        xr = import_xarray()
        plant = self.config.plant_type
        t = np.asarray(self.traces["t"])
        coords = {
            "t": (
                "t",
                t,
                {"units": cf_unit(plant.unit("t")), "long_name": trace_long_name("t", plant)},
            )
        }
        data = {}
        for name, value in self.traces.items():
            if name == "t":
                continue
            value = np.asarray(value)
            attrs = {
                "units": cf_unit(trace_unit(name, plant)),
                "long_name": trace_long_name(name, plant),
            }
            if value.ndim == 1:
                data[name] = (("t",), value, attrs)
            elif value.ndim == 2:
                if "component" not in coords:
                    labels = (
                        list(plant.outputs)
                        if len(plant.outputs) == value.shape[1]
                        else (list(range(value.shape[1])))
                    )
                    coords["component"] = (
                        "component",
                        labels,
                        {"long_name": "output component (input i drives output i)"},
                    )
                data[name] = (("t", "component"), value, attrs)
            else:
                data[name] = (
                    ("t", *(f"{name}_dim{i}" for i in range(1, value.ndim))),
                    value,
                    attrs,
                )
        for name, value in self.summary.items():
            v = np.nan if value is None else value
            data[name] = (
                (),
                np.asarray(v),
                {"units": cf_unit(summary_unit(name, plant)), "long_name": long_name(name)},
            )
        attrs = {
            "title": f"fpijax run '{self.config.name}'",
            "plant_type": plant.name,
            "config": json.dumps(json_ready(self.config.to_dict()), sort_keys=True),
            "Conventions": "CF-1.8",
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_dict(self) -> dict[str, Any]:
        """Plain Python data: the config, the summary with its units, and every trace as
        a list (NaN as None)."""
        return {
            "name": self.config.name,
            "plant_type": self.config.plant_type.name,
            "config": json_ready(self.config.to_dict()),
            "summary": json_ready(dict(self.summary)),
            "units": self.units(),
            "traces": json_ready(dict(self.traces)),
        }

    @classmethod
    def load(cls, path: str | Path) -> RunResult:
        """A run read back from its directory (see :func:`fpijax.load`)."""
        return read(cls, path)

"""The result of a sweep (:class:`SweepResult`), as :func:`fpijax.sweep` makes it, and one
of its grid points (:class:`SelectedPoint`).

A core module, so that every layer may hold one: batch makes it, io writes and reads its
directory, plots maps it. It follows the protocol of :mod:`fpijax._result`: ``table``,
``to_dict``, ``units``, ``sel`` and ``to_xarray`` are its own; ``plot`` and ``save`` go
through ``draw`` and ``write`` (registered by :mod:`fpijax.plots` and :mod:`fpijax.io`),
``load`` through ``read``.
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
from fpijax._result import Result, draw, read
from fpijax._run_result import format_value, import_xarray, summary_table
from fpijax._units import cf_unit, key_long_name, key_unit, long_name, summary_unit

# How the sweep table names the counted flags that are not self-explaining.
FLAG_WORDS = {"overflow": "overflow (clipped cycles)", "overflow_q": "sigma_q clipped at D_q"}


class SelectedPoint(dict, Result):
    """The summaries of one grid point (a dict name → value), as :meth:`SweepResult.sel`
    returns them; ``selected`` maps each axis to the grid value that was chosen, ``config``
    is the sweep's (None where unknown). A point has a table, no figure of its own."""

    selected: dict[str, float]

    def __init__(
        self, values: Mapping[str, Any], selected: Mapping[str, float], config: Any = None
    ):
        super().__init__(values)
        self.selected = dict(selected)
        self.config = config

    def table(self) -> str:
        """The chosen grid values, then the summaries with units (where the config is known)."""
        where = ", ".join(f"{k} = {v:g}" for k, v in self.selected.items())
        plant = getattr(self.config, "plant_type", None)
        if plant is None:
            rows = _unitless_table(self)
        else:
            rows = summary_table(self, plant)
        return f"at {where}:\n{rows}" if where else rows

    def to_dict(self) -> dict[str, Any]:
        """Plain Python data: ``selected`` and the summaries (NaN as None)."""
        return {"selected": dict(self.selected), "summary": json_ready(dict(self))}

    def __repr__(self) -> str:
        where = ", ".join(f"{k}={v:g}" for k, v in self.selected.items())
        return f"SelectedPoint({where}: {dict.__repr__(self)})"


def _unitless_table(summary: Mapping[str, Any]) -> str:
    """``name  value`` lines, aligned, for summaries whose plant is not known."""
    rows = [(k, format_value(v)) for k, v in summary.items()]
    w0 = max((len(k) for k, _ in rows), default=0)
    return "\n".join(f"  {k:<{w0}}  {v}" for k, v in rows)


@dataclass
class SweepResult(Result):
    """A finished sweep. ``summary[name]`` is an array shaped like the grid (``shape``), with
    axes in ``axes`` order; ``floor`` holds the exact-model (plant = model) summaries.
    ``selected`` maps the axes a :meth:`sel` fixed to the grid values it chose."""

    config: Any  # a fpijax.Config (core holds no config import)
    axes: tuple  # of fpijax.batch._grid.Axis, in grid order
    summary: dict[str, np.ndarray] = field(repr=False)
    floor: dict[str, Any] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict, repr=False)
    selected: dict[str, float] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.values.size for a in self.axes)

    @property
    def coords(self) -> dict[str, np.ndarray]:
        return {a.name: a.values for a in self.axes}

    def units(self) -> dict[str, str]:
        """Summary name and axis name → unit ('' where dimensionless)."""
        plant = self.config.plant_type
        out = {a.name: key_unit(self.config, a.keys[0]) for a in self.axes}
        out.update({k: summary_unit(k, plant) for k in self.summary})
        return out

    def _axis_index(self, name: str) -> int:
        name = name.replace("__", ".")
        names = [a.name for a in self.axes]
        if name in names:
            return names.index(name)
        short = [i for i, a in enumerate(self.axes) if a.name.split(".")[-1] == name]
        if len(short) == 1:
            return short[0]
        if len(short) > 1:
            raise KeyError(
                f"axis {name!r} is ambiguous: {', '.join(names[i] for i in short)}; give the "
                "dotted name (sel({'plant.m2': 1.0}) or sel(plant__m2=1.0))"
            )
        raise KeyError(f"no axis {name!r}; axes are {', '.join(names)}")

    def sel(self, selection: Mapping[str, float] | None = None, strict: bool = True, **coords):
        """Pick the grid point nearest to each given coordinate.

        ``result.sel(m2=1.2)``, ``result.sel(plant__m2=1.2)`` or ``result.sel({"plant.m2": 1.2})``.
        Returns a SweepResult over the remaining axes, or a :class:`SelectedPoint` (a dict of
        scalars) when none remain. Either says which grid values were chosen in its
        ``selected`` attribute (axis name → value). A coordinate outside the axis's range
        (beyond half a grid step of its ends) is refused with ValueError, unless
        ``strict=False`` (then the nearest end is taken: what a slice "at the model's
        value" wants); one that is not a finite number always is; an unknown axis is a
        KeyError.
        """
        wanted = {**(selection or {}), **coords}
        index: list[Any] = [slice(None)] * len(self.axes)
        chosen = dict(self.selected)
        for name, value in wanted.items():
            i = self._axis_index(name)
            axis = self.axes[i]
            values = np.asarray(axis.values, dtype=float)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"sel: {axis.name}: got {value!r}; allowed: a number") from None
            if not math.isfinite(v):
                raise ValueError(f"sel: {axis.name}: got {value!r}; allowed: a finite number")
            lo, hi = float(np.min(values)), float(np.max(values))
            step = float(np.min(np.diff(np.sort(values)))) if values.size > 1 else 0.0
            slack = 0.5 * step + 1e-9 * max(abs(lo), abs(hi), 1e-300)
            if strict and (v < lo - slack or v > hi + slack):
                raise ValueError(
                    f"sel: {axis.name} = {v:g} is outside the grid's range {lo:g} … {hi:g}"
                    + (f" ({values.size} values)" if values.size > 1 else " (a single value)")
                )
            if isinstance(index[i], int):
                raise ValueError(f"sel: {axis.name} given twice")
            index[i] = int(np.argmin(np.abs(values - v)))
            chosen[axis.name] = float(values[index[i]])
        keep = [a for a, ix in zip(self.axes, index) if isinstance(ix, slice)]
        picked = {k: v[tuple(index)] for k, v in self.summary.items()}
        if not keep:
            return SelectedPoint({k: v.item() for k, v in picked.items()}, chosen, self.config)
        return SweepResult(self.config, tuple(keep), picked, self.floor, self.manifest, chosen)

    def plot(self, name: str | None = None, ax=None):
        """The map of one summary (1-D curve or 2-D heatmap), drawn by :mod:`fpijax.plots`.

        **Arguments:**

        - `name`: the summary to map, or None for the default maps' figure.
        - `ax`: the matplotlib axes to draw one summary on (made if None).

        **Returns:**

        The Figure.
        """
        return draw(self, name=name, ax=ax)

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs the ``xarray`` extra); ``.to_netcdf()`` exports it.

        One data variable per summary over the grid's axes (dimension names are the axis
        names), each coordinate and variable with CF ``units`` and ``long_name``
        attributes ('1' where dimensionless); the floor's summaries and ``selected`` are
        Dataset attributes."""
        xr = import_xarray()
        plant = self.config.plant_type
        dims = [a.name for a in self.axes]
        data = {
            k: (
                dims,
                v,
                {"units": cf_unit(summary_unit(k, plant)), "long_name": long_name(k)},
            )
            for k, v in self.summary.items()
        }
        coords = {}
        for a in self.axes:
            attrs = {
                "units": cf_unit(key_unit(self.config, a.keys[0])),
                "long_name": key_long_name(self.config, a.keys[0]),
            }
            if len(a.keys) > 1:
                attrs["tied_keys"] = ", ".join(a.keys)
            coords[a.name] = (a.name, a.values, attrs)
        attrs = {
            "title": f"fpijax sweep '{self.config.name}'",
            "plant_type": plant.name,
            "config": json.dumps(json_ready(self.config.to_dict()), sort_keys=True),
            "tied_keys": json.dumps({a.name: list(a.keys) for a in self.axes}),
            "Conventions": "CF-1.8",
        }
        for k, v in self.floor.items():
            if isinstance(v, (bool, int, float)) and not isinstance(v, bool):
                attrs[f"floor_{k}"] = v
            elif isinstance(v, (bool, np.bool_)):
                attrs[f"floor_{k}"] = int(v)
        if self.selected:
            attrs["selected"] = json.dumps(self.selected)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def table(self) -> str:
        """The floor and the range over the grid of each real summary, with units, and the
        count of points flagged (what ``fpijax sweep`` prints)."""
        plant = self.config.plant_type
        names = [k for k, v in self.summary.items() if np.asarray(v).dtype.kind == "f"]
        rows = []
        for k in names:
            v = np.asarray(self.summary[k], dtype=float)
            finite = v[np.isfinite(v)]
            lo = f"{finite.min():.4e}" if finite.size else "-"
            hi = f"{finite.max():.4e}" if finite.size else "-"
            floor = self.floor.get(k)
            floor = f"{floor:.4e}" if isinstance(floor, float) and math.isfinite(floor) else "-"
            rows.append((k, floor, lo, hi, summary_unit(k, plant)))
        head = ("summary", "floor", "grid min", "grid max", "unit")
        widths = [max(len(r[i]) for r in [head, *rows]) for i in range(5)]

        def line(r):
            cells = (
                f"{c:<{w}}" if i in (0, 4) else f"{c:>{w}}"
                for i, (c, w) in enumerate(zip(r, widths))
            )
            return ("  " + "  ".join(cells)).rstrip()

        lines = [line(head), *(line(r) for r in rows)]
        counts = {
            k: int(np.sum(np.asarray(self.summary[k]) != 0))
            for k in ("overflow", "overflow_q", "diverged", "floor_diverged", "start_failed")
            if k in self.summary
        }
        if counts:
            lines.append(
                "  points with "
                + ", ".join(f"{FLAG_WORDS.get(k, k)}: {n}" for k, n in counts.items())
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain Python data: the config, the axes, every summary as nested lists over the
        grid (NaN as None), the floor, ``selected`` and the units."""
        return {
            "name": self.config.name,
            "plant_type": self.config.plant_type.name,
            "config": json_ready(self.config.to_dict()),
            "axes": [
                {
                    "name": a.name,
                    "keys": list(a.keys),
                    "values": json_ready(a.values),
                    "key_values": json_ready(dict(a.key_values)),
                }
                for a in self.axes
            ],
            "summary": json_ready(dict(self.summary)),
            "floor": json_ready(dict(self.floor)),
            "selected": dict(self.selected),
            "units": self.units(),
        }

    @classmethod
    def load(cls, path: str | Path) -> SweepResult:
        """A sweep read back from its directory, checked against itself (see
        :func:`fpijax.load`)."""
        return read(cls, path)

"""``fpijax.rank``: which parameters must I identify precisely? A direct, ranked answer.

For every model parameter of the config's plant type, one at a time, the exact plant is
given that parameter off the model's value by −50 %, −10 %, +10 % and +50 %, every other
plant parameter at the model's value (plant-only ones, such as two_mass's friction, at 0):
each row measures that one parameter's error alone. A parameter whose model value is 0 gets
the absolute steps −0.5, −0.1, +0.1 and +0.5 in its own unit instead. Steps that leave the
parameter's declared range are skipped (NaN). Every point runs adaptive and non-adaptive,
all in one batched call with the exact-model floor, and the reading is the significance
ratio σ_d,max / σ_d,max(floor) of SPEC §8.

Bands (thresholds chosen so that they read as a control researcher would put it):

- **identify precisely**: a 10 % error already lifts σ_d to at least ``PRECISE`` = 10× the
  exact-model floor;
- **can stay rough**: even a 50 % error stays below ``ROUGH`` = 3× the floor;
- **moderate**: everything between.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._jsonio import close_figure, json_ready
from fpijax.io._config import Config, load_config, normalize_overrides

STEPS = (-0.5, -0.1, 0.1, 0.5)  # relative to the model's value (absolute where it is 0)
PRECISE = 10.0  # ratio at ±10 % from which a parameter must be identified precisely
ROUGH = 3.0  # ratio at ±50 % below which a parameter can stay rough
BANDS = ("identify precisely", "moderate", "can stay rough")
# A ratio whose run saturated or diverged is a bound, not a measurement: it is marked.
MARKS = {"overflow": "*", "diverged": "!"}
MARK_TEXT = {
    "overflow": "the deformation overflowed (|r| reached D and was clipped): the ratio is a "
    "bound, not a measurement; raise controller.D",
    "diverged": "the adaptive run diverged: the ratio covers the cycles before it",
}


def _band(ratios: Mapping[float, float]) -> str:
    small = np.nanmax([ratios.get(-0.1, np.nan), ratios.get(0.1, np.nan), -np.inf])
    large = np.nanmax([ratios.get(s, np.nan) for s in STEPS] + [-np.inf])
    if small >= PRECISE:
        return BANDS[0]
    if large < ROUGH:
        return BANDS[2]
    return BANDS[1]


@dataclass
class RankRow:
    key: str  # plant.<name>
    unit: str
    model_value: float
    absolute: bool  # steps are absolute (the model value is 0)
    values: dict[float, float]  # step → plant value (NaN where outside the declared range)
    ratio: dict[float, float]  # step → sigma_d_ratio (adaptive)
    saturated: dict[float, str]  # step → "" or why the ratio is a bound: overflow, diverged
    error_adaptive: float  # error_max at the worst step, adaptive
    error_fixed: float  # the same point without adaptation
    fixed_diverged: bool
    band: str

    @property
    def score(self) -> float:
        finite = [v for v in self.ratio.values() if np.isfinite(v)]
        return max(finite) if finite else float("nan")


@dataclass
class RankResult:
    """A ranked table, most significant parameter first. ``rows`` are :class:`RankRow`."""

    config: Config
    rows: list[RankRow]
    info: dict[str, Any] = field(default_factory=dict)

    def table(self) -> str:
        """The ranked table as text (ratios: σ_d,max over the exact-model floor)."""
        y = self.config.plant_type.unit("y")
        head = [
            "parameter",
            "unit",
            "model",
            *[_step_label(s) for s in STEPS],
            f"error adaptive / fixed ({y})",
            "band",
        ]
        lines = []
        for r in self.rows:
            steps = [
                (f"{r.ratio[s]:.3g}" + MARKS.get(r.saturated[s], ""))
                if np.isfinite(r.ratio[s])
                else "-"
                for s in STEPS
            ]
            fixed = "diverged" if r.fixed_diverged else f"{r.error_fixed:.2e}"
            lines.append(
                [
                    r.key.removeprefix("plant."),
                    r.unit or "-",
                    f"{r.model_value:g}" + (" (abs. steps)" if r.absolute else ""),
                    *steps,
                    f"{r.error_adaptive:.2e} / {fixed}",
                    r.band,
                ]
            )
        widths = [max(len(row[i]) for row in [head, *lines]) for i in range(len(head))]
        fmt = lambda row: "  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip()  # noqa: E731
        title = (
            f"rank '{self.config.name}' ({self.config.plant_type.name}): sigma_d ratio over "
            f"the exact-model floor, one plant parameter off the model at a time"
        )
        legend = (
            f"bands: identify precisely if a 10 % error gives ratio >= {PRECISE:g}; can "
            f"stay rough if a 50 % error stays below {ROUGH:g}; errors at the worst step"
        )
        marks = sorted({m for r in self.rows for m in r.saturated.values() if m})
        notes = [f"{MARKS[m]} {MARK_TEXT[m]}" for m in marks]
        return "\n".join([title, fmt(head), *map(fmt, lines), legend, *notes])

    def to_dict(self) -> dict:
        return json_ready(
            {
                "config": self.config.to_dict(),
                "steps": list(STEPS),
                "thresholds": {"precise": PRECISE, "rough": ROUGH},
                "floor": self.info.get("floor"),
                "rows": [
                    {
                        "parameter": r.key,
                        "unit": r.unit,
                        "model_value": r.model_value,
                        "absolute_steps": r.absolute,
                        "plant_values": {str(s): r.values[s] for s in STEPS},
                        "sigma_d_ratio": {str(s): r.ratio[s] for s in STEPS},
                        "saturated": {str(s): r.saturated[s] for s in STEPS},
                        "error_max_adaptive": r.error_adaptive,
                        "error_max_fixed": r.error_fixed,
                        "fixed_diverged": r.fixed_diverged,
                        "band": r.band,
                    }
                    for r in self.rows
                ],
                "wall_seconds": self.info.get("wall_seconds"),
            }
        )

    def csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        y = self.config.plant_type.unit("y")
        writer.writerow(
            [
                "parameter",
                "unit",
                "model_value",
                *[f"sigma_d_ratio at {_step_label(s)}" for s in STEPS],
                f"error_max_adaptive [{y}]",
                f"error_max_fixed [{y}]",
                "band",
            ]
        )
        for r in self.rows:
            writer.writerow(
                [
                    r.key,
                    r.unit,
                    r.model_value,
                    *[r.ratio[s] for s in STEPS],
                    r.error_adaptive,
                    r.error_fixed,
                    r.band,
                ]
            )
        return buffer.getvalue()

    def plot(self, ax=None):
        """Grouped bars of log10 ratio, one group per parameter (most significant first)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(
                figsize=(max(6.0, 0.9 * len(self.rows) + 2), 4.0), layout="constrained"
            )
        width = 0.8 / len(STEPS)
        x = np.arange(len(self.rows))
        for i, step in enumerate(STEPS):
            heights = [r.ratio[step] for r in self.rows]
            ax.bar(
                x + (i - (len(STEPS) - 1) / 2) * width,
                heights,
                width,
                label=_step_label(step),
                color=plt.cm.coolwarm(i / (len(STEPS) - 1)),
            )
        ax.set_yscale("log")
        ax.axhline(1.0, color="k", lw=0.8, ls=":", label="1 = exact-model floor")
        ax.axhline(PRECISE, color="C3", lw=0.8, ls="--", label=f"{PRECISE:g}: identify precisely")
        ax.axhline(ROUGH, color="C2", lw=0.8, ls="--", label=f"{ROUGH:g}: can stay rough")
        ax.set_xticks(
            x,
            [r.key.removeprefix("plant.") + (f"\n({r.unit})" if r.unit else "") for r in self.rows],
        )
        ax.set_ylabel("σ_d ratio over the floor (1)")
        if any(m for r in self.rows for m in r.saturated.values()):
            ax.bar(
                [],
                [],
                color="white",
                edgecolor="0.2",
                hatch="///",
                label="saturated or diverged: a bound",
            )
        ax.set_title(f"{self.config.plant_type.name}: one parameter off the model at a time")
        ax.legend(fontsize="small", ncols=2)
        return ax

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write rank.json, rank.csv and rank.png to ``out``."""
        from fpijax.io._results import prepare_directory, write_figure, write_json, write_text

        out = Path(out)
        prepare_directory(out, force)
        write_json(out / "rank.json", self.to_dict())
        write_text(out / "rank.csv", self.csv())
        fig = self.plot().figure
        write_figure(out / "rank.png", fig)
        close_figure(fig)
        return out


def _step_label(step: float) -> str:
    return f"{step * 100:+.0f}%"


def rank(config=None, *, batch_size: int = 4096, **overrides) -> RankResult:
    """Rank the config's plant parameters by how much a model error in each matters.

    See the module docstring for the steps and bands. Keyword overrides use ``section__key``
    as in :func:`fpijax.run`.
    """
    from fpijax.batch._sweep import evaluate_with_floors, model_value

    start = time.perf_counter()
    cfg = load_config(config, normalize_overrides(overrides))
    plant = cfg.plant_type
    names = plant.model_params
    floor = {f"plant.{k}": model_value(cfg, f"plant.{k}") for k in plant.params}
    points, meta = [], []
    for name in names:
        key, param = f"plant.{name}", plant.params[name]
        base = floor[key]
        absolute = base == 0.0
        for step in STEPS:
            value = base + step if absolute else base * (1.0 + step)
            valid = param.problem(value) is None
            meta.append((name, step, value if valid else float("nan")))
            point = dict(floor)
            point[key] = value if valid else base
            points.append(point)
    keys = sorted(floor)
    values = {k: np.array([p[k] for p in points] * 2) for k in keys}
    values["controller.adaptive"] = np.array([1.0] * len(points) + [0.0] * len(points))
    summary, timings, base_floor = evaluate_with_floors(
        cfg,
        values,
        batch_size,
        extra_floor={"controller.adaptive": np.array([1.0])},
        progress=False,
    )
    n = len(points)
    rows = []
    for i, name in enumerate(names):
        idx = range(i * len(STEPS), (i + 1) * len(STEPS))
        valid = [j for j in idx if np.isfinite(meta[j][2])]
        ratio = {
            meta[j][1]: (float(summary["sigma_d_ratio"][j]) if j in valid else np.nan) for j in idx
        }
        saturated = {
            meta[j][1]: "diverged"
            if summary["diverged"][j]
            else "overflow"
            if summary["overflow"][j] > 0
            else ""
            for j in idx
        }
        worst = max(valid, key=lambda j: summary["sigma_d_ratio"][j]) if valid else idx[0]
        rows.append(
            RankRow(
                key=f"plant.{name}",
                unit=plant.params[name].unit,
                model_value=floor[f"plant.{name}"],
                absolute=floor[f"plant.{name}"] == 0.0,
                values={meta[j][1]: meta[j][2] for j in idx},
                ratio=ratio,
                saturated=saturated,
                error_adaptive=float(summary["error_max"][worst]),
                error_fixed=float(summary["error_max"][n + worst]),
                fixed_diverged=bool(summary["diverged"][n + worst]),
                band=_band(ratio),
            )
        )
    rows.sort(key=lambda r: -r.score if np.isfinite(r.score) else np.inf)
    info = {
        "floor": {k: float(v) for k, v in base_floor.items()},
        "wall_seconds": time.perf_counter() - start,
        "points": 2 * n,
        "compile_seconds": timings["compile_seconds"],
        "run_seconds": timings["run_seconds"],
    }
    return RankResult(cfg, rows, info)

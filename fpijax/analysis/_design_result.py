"""``fpijax.analysis._design_result``: what ``fpijax design`` reports and writes.

:class:`DesignResult` follows the result protocol (:mod:`fpijax._result`): ``table()``,
``to_dict()``, ``plot()`` and ``save(out)``, which writes design.json, design.yaml (the
designed experiment, which ``fpijax rank`` runs as it is) and design.png.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fpijax._jsonio import json_ready
from fpijax._result import Result, draw
from fpijax.config._config import Config
from fpijax.io._writers import writer


def nominal_traces(floor: Config, designed_floor: Config | None) -> dict:
    """{'t', 'before', 'after'}: the nominal output y_N along the preset's and the designed
    floor run ((cycles,) or (cycles, m); 'after' None without a design)."""
    from fpijax.analysis._identifiability import floor_run

    def y_nominal(cfg):
        tr = floor_run(cfg)[1]
        return np.stack([tr[f"{o}_nominal"] for o in cfg.plant_type.outputs], axis=-1), tr["t"]

    before, t = y_nominal(floor)
    after = y_nominal(designed_floor)[0] if designed_floor is not None else None
    return {"t": t, "before": before, "after": after}


def _sd(x) -> str:
    return "∞" if x == math.inf else f"{100 * x:.3g} %"


@dataclass
class DesignResult(Result):
    """The designed experiment.

    ``chosen`` {nominal key: value}; ``designed`` the config with them (None when no
    feasible point was found); ``sd_before``/``sd_after`` {for key: sd}; ``criterion_before``
    and ``criterion_after`` (the largest sd, or log det of the FIM⁻¹ block with
    criterion 'D'); ``history`` one record per iteration ({value, objective, theta,
    feasible, sd, qmax}, arrays over the starts); ``force_limit`` per input component
    (None: no limit); ``traces`` the nominal before and after.
    """

    config: Config
    designed: Config | None
    for_keys: tuple[str, ...]
    ranges: dict
    criterion: str
    force_limit: list | None
    preset_force: list
    settings: dict
    chosen: dict
    criterion_before: float
    criterion_after: float
    sd_before: dict
    sd_after: dict
    history: list = field(default_factory=list, repr=False)
    traces: dict = field(default_factory=dict, repr=False)
    timings: dict = field(default_factory=dict, repr=False)

    @property
    def feasible(self) -> bool:
        return self.designed is not None

    def end_points(self) -> list[dict]:
        """Every start's last iterate: θ, its log-criterion, feasibility, max |Q|."""
        last = self.history[-1]
        keys = list(self.ranges)
        return [{"theta": dict(zip(keys, map(float, last["theta"][s]), strict=True)),
                 "log_criterion": float(last["value"][s]), "feasible": bool(last["feasible"][s]),
                 "force_max": [float(q) for q in last["qmax"][s]]}
                for s in range(last["value"].shape[0])]

    def table(self) -> str:
        """Before and after, the chosen values and the constraint."""
        unit = self.config.plant_type.unit("u")
        limit = ("none" if self.force_limit is None else
                 ", ".join(f"{q:.4g}" for q in self.force_limit) + f" {unit}")
        what = "the largest sd" if self.criterion == "sd" else "log det of the FIM⁻¹ block"
        lines = [f"design '{self.config.name}' ({self.config.plant_type.name}) for "
                 f"{', '.join(self.for_keys)}: minimising {what}; force limit {limit}; "
                 f"{self.settings['starts']} starts x {self.settings['steps']} steps"]
        if not self.feasible:
            lines.append("no feasible point was found: every iterate diverged, overflowed or "
                         "passed the force limit")
            return "\n".join(lines)
        for key, value in self.chosen.items():
            lo, hi = self.ranges[key]
            lines.append(f"  {key}: {float(self.config.get(key)):.6g} -> {value:.6g}  "
                         f"(range {lo:g}..{hi:g})")
        for key in self.for_keys:
            lines.append(f"  sd of {key}: {_sd(self.sd_before[key])} -> {_sd(self.sd_after[key])}"
                         f"{'  (learnable)' if self.sd_after[key] <= 0.1 else ''}")
        fmt = (lambda x: _sd(x)) if self.criterion == "sd" else (lambda x: f"{x:.4g}")
        lines.append(f"  criterion: {fmt(self.criterion_before)} -> {fmt(self.criterion_after)}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data: what design.json holds."""
        inf = lambda x: "inf" if x == math.inf else x  # noqa: E731
        return json_ready({
            "table": self.table(),  # the findings as printed (fpijax report reads it back)
            "config": self.config.to_dict(),
            "for": list(self.for_keys),
            "vary": {k: list(v) for k, v in self.ranges.items()},
            "criterion": self.criterion,
            "force_limit": self.force_limit,
            "preset_force_max": self.preset_force,
            "settings": self.settings,
            "feasible": self.feasible,
            "chosen": self.chosen,
            "criterion_before": inf(self.criterion_before),
            "criterion_after": inf(self.criterion_after),
            "sd_before": {k: inf(v) for k, v in self.sd_before.items()},
            "sd_after": {k: inf(v) for k, v in self.sd_after.items()},
            "starts": self.end_points(),
            "history": {"log_criterion": [r["value"].tolist() for r in self.history],
                        "feasible": [r["feasible"].tolist() for r in self.history]},
            "timings": self.timings,
        })

    def plot(self, ax=None):
        """The criterion over the iterations of every start, and the nominal before and
        after (drawn by :func:`fpijax.plots.plot_design`)."""
        return draw(self, ax=ax)


@writer(DesignResult, "design")
def write_design(result: DesignResult):
    """The files of a design (:meth:`DesignResult.save` writes them): design.yaml (the
    designed experiment, when feasible), design.png, then design.json
    (:meth:`DesignResult.to_dict`)."""
    files = {}
    if result.designed is not None:
        data = result.designed.to_dict()
        data["description"] = (f"designed by fpijax design for {', '.join(result.for_keys)}: "
                               + ", ".join(f"{k} = {v:.6g}" for k, v in result.chosen.items()))
        files["design.yaml"] = data  # a mapping: written as YAML
    files["design.json"] = result.to_dict()
    return files, lambda: {"design": result.plot()}

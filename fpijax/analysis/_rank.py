"""``fpijax.rank``: which parameters must I identify precisely? A direct, ranked answer.

For every model parameter of the config's plant type, one at a time, the exact plant is
given that parameter off the model's value by −50 %, −10 %, +10 % and +50 %, every other
plant parameter at the model's value (plant-only ones, such as two_mass's friction, at 0):
each row measures that one parameter's error alone. A parameter whose model value is 0 gets
the absolute steps −0.5, −0.1, +0.1 and +0.5 in its own unit instead. Every step runs
adaptive and non-adaptive, all in one batched call with the exact-model floor.

**What decides the band** (docs/method.md, "Reading the metric"): the elasticity of the
response mismatch, which does not move with the control cycle τ or the augmentation D,

    E(step) = (mismatch_rel(step) − mismatch_rel(floor)) / |step|,
    E10 = the larger E of the ±10 % steps,  E50 = the larger E of the ±50 % steps:

- **identify precisely**: E10 ≥ 1 (a 10 % error makes the model mispredict the response by
  more than 10 % of what the task demands);
- **can stay rough**: E50 < 0.1 (even a 50 % error stays harmless);
- **moderate**: everything between;
- **not measured**: no ±10 % step could be measured.

The significance ratio σ_d,max / σ_d,max(floor) (the paper's reading) is shown beside E; it
scales with 1/τ, so it does not decide.

**Step statuses.** ``measured``; ``skipped`` (outside the parameter's declared range: not
run); ``cannot start`` (the exact plant has no finite initial state there); ``diverged``
(the adaptive closed loop broke: itself a finding); ``overflowed`` (the deformation clipped
at D: the values are bounds); ``floor-diverged`` (the exact-model floor run diverged). Only
measured steps give E. A step that cannot start, diverged or overflowed caps the band at
*moderate* or above (never *can stay rough*), and so does a missing ±50 % measurement: rough
needs evidence. Where the nominal demands no response (y_N^(r) ≡ 0, a constant setpoint),
mismatch_rel is NaN and the band falls back on the ratio (≥ 10 at ±10 %: precise; < 3 at
±50 %: rough), with that caveat in the table.

**Model forms beside the parameters** (``forms=["arm2_no_coriolis"]``, SPEC §9.2). Each named
plant type is a row ``model.type=<name>``: the exact plant at the model's values, controlled
through that model form (its parameters at the config's model values where the names match,
else at the form's defaults). A form error has no relative step: its E is the excess itself,
E = mismatch_rel(form) − mismatch_rel(the form controlling itself), the same number in E10 and
E50, with the same bands. Its ratio is over that floor too. Each distinct form is one more
pair of compiled programs (the form and its floor), run once however many steps there are.
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._jsonio import close_figure, json_ready
from fpijax._result import Result, draw, write
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.io._atomic import write_json, write_text
from fpijax.io._directories import prepare_directory
from fpijax.io._figures import write_figure

STEPS = (-0.5, -0.1, 0.1, 0.5)  # relative to the model's value (absolute where it is 0)
SMALL, LARGE = (-0.1, 0.1), (-0.5, 0.5)
PRECISE = 1.0  # E10 from which a parameter must be identified precisely
ROUGH = 0.1  # E50 below which a parameter can stay rough
# The fallback where the nominal demands no response (mismatch_rel is NaN): the ratio.
PRECISE_RATIO, ROUGH_RATIO = 10.0, 3.0
BANDS = ("identify precisely", "moderate", "can stay rough", "not measured")
STATUSES = ("measured", "skipped", "cannot start", "diverged", "overflowed", "floor-diverged")
# How a step that is not a plain measurement shows in the table.
MARKS = {"skipped": "skip", "cannot start": "nostart", "diverged": "div", "overflowed": "*",
         "floor-diverged": "fdiv"}
# Steps whose closed loop broke or saturated: the band is then never "can stay rough".
BROKEN = ("cannot start", "diverged", "overflowed")
STATUS_TEXT = {
    "skipped": "outside the parameter's declared range: not run",
    "cannot start": "the exact plant's initial state or first force is not finite there "
    "(fpijax check explains)",
    "diverged": "the adaptive closed loop diverged: the error breaks the control",
    "overflowed": "the deformation overflowed (|r| reached D and was clipped): the ratio is a "
    "bound; raise controller.D",
    "floor-diverged": "the exact-model floor run diverged: nothing to compare with",
}


@dataclass
class RankRow:
    """One parameter's steps and band. Dicts are keyed by the step (−0.5 … 0.5)."""

    key: str  # plant.<name>
    unit: str
    model_value: float
    absolute: bool  # steps are absolute (the model value is 0)
    values: dict[float, float]  # plant value (NaN where skipped)
    status: dict[float, str]  # one of STATUSES
    ratio: dict[float, float]  # sigma_d_ratio, adaptive (NaN where skipped)
    mismatch_rel: dict[float, float]  # adaptive (NaN where skipped)
    elasticity: dict[float, float]  # E; NaN unless measured
    E10: float  # larger E of the measured ±10 % steps (NaN: none measured)
    E50: float  # larger E of the measured ±50 % steps (NaN: none measured)
    worst: float | None  # the measured step with the largest E (or ratio), or None
    error_adaptive: float  # error_max at the worst step, adaptive (NaN: no worst step)
    error_fixed: float  # the same point without adaptation
    fixed_diverged: bool
    band: str
    basis: str  # what the band rests on, in words
    form: bool = False  # a model-form row (model.type=<name>): one measurement, no steps

    @property
    def score(self) -> float:
        """The sort key: E10, else E50, else the largest finite ratio."""
        for v in (self.E10, self.E50):
            if np.isfinite(v):
                return v
        finite = [v for v in self.ratio.values() if np.isfinite(v)]
        return max(finite) if finite else float("nan")


def _band(row_status: dict, e10: float, e50: float, by_ratio: bool) -> tuple[str, str]:
    """(band, what it rests on). ``e10``/``e50`` are E, or the ratios where ``by_ratio``."""
    precise, rough = (PRECISE_RATIO, ROUGH_RATIO) if by_ratio else (PRECISE, ROUGH)
    name = "ratio" if by_ratio else "E"
    broken = sorted({f"{step_label(s)} {st}" for s, st in row_status.items() if st in BROKEN})
    caveat = "; the nominal demands no response (y_N^(r) = 0): read on the ratio"
    caveat = caveat if by_ratio else ""
    if not np.isfinite(e10):
        why = ", ".join(f"{step_label(s)} {row_status[s]}" for s in SMALL)
        return BANDS[3], f"no measured ±10 % step ({why}){caveat}"
    if e10 >= precise:
        return BANDS[0], f"{name}10 = {e10:.3g} >= {precise:g}{caveat}"
    if broken:
        return BANDS[1], f"{name}10 = {e10:.3g}; not rough: {', '.join(broken)}{caveat}"
    if not np.isfinite(e50):
        return BANDS[1], f"{name}10 = {e10:.3g}; not rough: no measured ±50 % step{caveat}"
    if e50 < rough:
        return BANDS[2], f"{name}50 = {e50:.3g} < {rough:g}{caveat}"
    both = f"{name}10 = {e10:.3g} < {precise:g}, {name}50 = {e50:.3g} >= {rough:g}"
    return BANDS[1], both + caveat


def _status(floor_diverged: bool, start_failed: bool, diverged: bool, overflow: int) -> str:
    if start_failed:
        return "cannot start"
    if floor_diverged:
        return "floor-diverged"
    if diverged:
        return "diverged"
    return "overflowed" if overflow > 0 else "measured"


def _largest(values: dict, steps) -> float:
    finite = [values[s] for s in steps if np.isfinite(values[s])]
    return max(finite) if finite else float("nan")


@dataclass
class RankResult(Result):
    """A ranked table, most significant parameter first. ``rows`` are :class:`RankRow`.

    The result protocol (:class:`fpijax._result.Result`): :meth:`table`, :meth:`to_dict`,
    :meth:`plot` and ``save(out, force=False)``, which writes rank.json, rank.csv and
    rank.png (:func:`write_rank`); besides them :meth:`markdown` and :meth:`csv`.
    """

    config: Config
    rows: list[RankRow]
    info: dict[str, Any] = field(default_factory=dict)

    def table(self) -> str:
        """The ranked table as text, with one line explaining each column and mark."""
        y = self.config.plant_type.unit("y")
        head = [
            "parameter",
            "unit",
            "model",
            *[f"ratio {step_label(s)}" for s in STEPS],
            "E10",
            "E50",
            f"error adaptive / fixed ({y})",
            "band",
        ]
        lines = []
        for r in self.rows:
            cells = _cells(r)
            fixed = "diverged" if r.fixed_diverged else _num(r.error_fixed, ".2e")
            lines.append(
                [
                    r.key.removeprefix("plant."),
                    r.unit or "-",
                    "form" if r.form else
                    f"{r.model_value:g}" + (" (abs. steps)" if r.absolute else ""),
                    *cells,
                    _num(r.E10, ".3g"),
                    _num(r.E50, ".3g"),
                    f"{_num(r.error_adaptive, '.2e')} / {fixed}",
                    r.band,
                ]
            )
        widths = [max(len(row[i]) for row in [head, *lines]) for i in range(len(head))]
        fmt = lambda row: "  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip()  # noqa: E731
        title = (
            f"rank '{self.config.name}' ({self.config.plant_type.name}): one plant parameter "
            "off the model at a time"
        )
        by_ratio = self.info.get("read_on") == "sigma_d_ratio"
        lead = ("ratio >= 10 at ±10 %" if by_ratio else f"E10 >= {PRECISE:g}",
                "ratio < 3 at ±50 %" if by_ratio else f"E50 < {ROUGH:g}")
        legend = [
            "ratio: sigma_d max over the exact-model floor's (the paper's reading; it scales "
            "with 1/dt, so it does not decide the band"
            + (" here either, except that the nominal demands no response: see why:)"
               if by_ratio else ")"),
            "E10, E50: the mismatch_rel a ±10 % / ±50 % error adds over the floor's, per unit "
            "of relative error (free of dt and D); errors at the step with the largest E",
            f"bands: identify precisely if {lead[0]}; can stay rough if {lead[1]}, a ±50 % step "
            f"was measured and no step {', '.join(BROKEN)}; moderate between",
        ]
        if any(r.form for r in self.rows):
            legend.append(
                "model.type=<form>: a model-form error, no step: its ratio is over the form "
                "controlling itself, and E10 = E50 = its mismatch_rel excess over that floor"
            )
        notes = []
        for status in STATUSES[1:]:
            where = [f"{r.key.removeprefix('plant.')} {step_label(s)}"
                     for r in self.rows for s in STEPS if r.status[s] == status]
            if where:
                notes.append(f"{MARKS[status]} = {status}, {STATUS_TEXT[status]}: "
                             + ", ".join(where))
        basis = [f"{r.key.removeprefix('plant.')}: {r.band}, {r.basis}" for r in self.rows]
        return "\n".join([title, fmt(head), *map(fmt, lines), *legend, *notes, "why:", *basis])

    def markdown(self) -> str:
        """The ranked table as Markdown (for a report or a README): E10, E50, the ratio per
        step (marked as in :meth:`table`), the errors at the worst step and the band."""
        y = self.config.plant_type.unit("y")
        head = ["parameter", "unit", "E10", "E50", *[step_label(s) for s in STEPS],
                f"error adaptive / fixed ({y})", "answer"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            fixed = "diverged" if r.fixed_diverged else _num(r.error_fixed, ".2e")
            cells = [r.key.removeprefix("plant."), r.unit or "—", _num(r.E10, ".3g"),
                     _num(r.E50, ".3g"), *_cells(r),
                     f"{_num(r.error_adaptive, '.2e')} / {fixed}", r.band]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data (NaN as None): the config, the steps, the thresholds, the floor and
        per row its steps, E10, E50, errors and band; what rank.json holds."""
        return json_ready(
            {
                "config": self.config.to_dict(),
                "steps": list(STEPS),
                "thresholds": {"E10_precise": PRECISE, "E50_rough": ROUGH,
                               "ratio_precise_fallback": PRECISE_RATIO,
                               "ratio_rough_fallback": ROUGH_RATIO},
                "floor": self.info.get("floor"),
                "rows": [
                    {
                        "parameter": r.key,
                        "unit": r.unit,
                        "model_value": r.model_value,
                        "absolute_steps": r.absolute,
                        "steps": {
                            str(s): {
                                "plant_value": r.values[s],
                                "status": r.status[s],
                                "sigma_d_ratio": r.ratio[s],
                                "mismatch_rel": r.mismatch_rel[s],
                                "elasticity": r.elasticity[s],
                            }
                            for s in STEPS
                        },
                        "E10": r.E10,
                        "E50": r.E50,
                        "worst_step": r.worst,
                        "error_max_adaptive": r.error_adaptive,
                        "error_max_fixed": r.error_fixed,
                        "fixed_diverged": r.fixed_diverged,
                        "band": r.band,
                        "basis": r.basis,
                        "form": r.form,
                    }
                    for r in self.rows
                ],
                "wall_seconds": self.info.get("wall_seconds"),
            }
        )

    def csv(self) -> str:
        """One row per parameter: per step the ratio, mismatch_rel and status; E10, E50, the
        errors, the band and what it rests on."""
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        y = self.config.plant_type.unit("y")
        per_step = [(f"{what} at {step_label(s)}", s, what)
                    for s in STEPS for what in ("sigma_d_ratio", "mismatch_rel", "status")]
        writer.writerow(
            [
                "parameter",
                "unit",
                "model_value",
                *[name for name, _, _ in per_step],
                "E10",
                "E50",
                f"error_max_adaptive [{y}]",
                f"error_max_fixed [{y}]",
                "band",
                "basis",
            ]
        )
        columns = {"sigma_d_ratio": "ratio", "mismatch_rel": "mismatch_rel", "status": "status"}
        for r in self.rows:
            writer.writerow(
                [
                    r.key,
                    r.unit,
                    r.model_value,
                    *[getattr(r, columns[what])[s] for _, s, what in per_step],
                    r.E10,
                    r.E50,
                    r.error_adaptive,
                    r.error_fixed,
                    r.band,
                    r.basis,
                ]
            )
        return buffer.getvalue()

    def plot(self, ax=None):
        """Two panels, most significant parameter first: the ratio per step and E10, E50
        against their thresholds (drawn by :func:`fpijax.plots.plot_rank`).

        **Arguments:**

        - `ax`: a pair of axes (made if None).

        **Returns:**

        The pair of axes.
        """
        return draw(self, ax=ax)


@write.register(RankResult)
def write_rank(result: RankResult, out: Path, *, force: bool = False) -> Path:
    """Write rank.json (:meth:`RankResult.to_dict`), rank.csv (:meth:`RankResult.csv`) and
    rank.png (:meth:`RankResult.plot`) to ``out``; :meth:`RankResult.save` calls it.

    **Arguments:**

    - `result`: the ranked table.
    - `out`: the result directory (created; refused if it holds foreign files).
    - `force`: replace the files of an earlier result there.

    **Returns:**

    ``out``.
    """
    prepare_directory(out, force)
    write_json(out / "rank.json", result.to_dict())
    write_text(out / "rank.csv", result.csv())
    fig = result.plot()[0].figure
    write_figure(out / "rank.png", fig)
    close_figure(fig)
    return out


def step_label(step: float) -> str:
    """'+10%': a step as the table and the figure name it."""
    return f"{step * 100:+.0f}%"


def _num(x: float, spec: str) -> str:
    return format(x, spec) if np.isfinite(x) else "-"


def _cells(r: RankRow) -> list[str]:
    """The per-step cells of a row; a form row has one measurement, shown once."""
    if r.form:
        return [_cell(r.ratio[STEPS[0]], r.status[STEPS[0]]) + " (form)"] + [""] * (len(STEPS) - 1)
    return [_cell(r.ratio[s], r.status[s]) for s in STEPS]


def _cell(ratio: float, status: str) -> str:
    if status == "measured":
        return f"{ratio:.3g}"
    if status == "overflowed":
        return f"{ratio:.3g}*"
    return MARKS[status]


def rank(config=None, *, batch_size: int | None = None, forms=(), client=None,
         **overrides) -> RankResult:
    """Rank the config's plant parameters by how much a model error in each matters.

    The module docstring gives the steps, statuses and bands.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` (None: the defaults).
    - `batch_size`: points per compiled call (default the sweep's).
    - `forms`: plant type names to rank as model forms (``model.type``) beside the
      parameters, one row each; :func:`model_forms` lists those that can model the plant.
    - `client`: a ``distributed.Client``: the closed loops run as tasks on its cluster
      (``fpijax[dask]``), bitwise as in this process; None runs them here.
    - `**overrides`: dotted keys as ``section__key=value``, as in :func:`fpijax.run`.

    **Returns:**

    A :class:`RankResult`, most significant row first (``table()``, ``to_dict()``,
    ``csv()``, ``markdown()``, ``plot()``, ``save(out)``).
    """
    from fpijax.batch._sweep import DEFAULT_BATCH, evaluate_with_floors, model_value

    batch_size = DEFAULT_BATCH if batch_size is None else batch_size
    start = time.perf_counter()
    cfg = load_config(config, normalize_overrides(overrides))
    forms = _form_names(cfg, forms)
    plant = cfg.plant_type
    names = plant.model_params
    floor = {f"plant.{k}": model_value(cfg, f"plant.{k}") for k in plant.params}
    points, where = [], {}  # where: (name, step) → index into points; skipped steps absent
    values = {}
    for name in names:
        key, param = f"plant.{name}", plant.params[name]
        base = floor[key]
        for step in STEPS:
            value = base + step if base == 0.0 else base * (1.0 + step)
            if param.problem(value) is not None:  # outside the declared range: not run
                values[name, step] = float("nan")
                continue
            values[name, step] = value
            where[name, step] = len(points)
            points.append({**floor, key: value})
    n = len(points)
    keys = sorted(floor)
    grid = {k: np.array([p[k] for p in points] * 2, dtype=float) for k in keys}
    grid["controller.adaptive"] = np.array([1.0] * n + [0.0] * n)
    summary, timings, base_floor = evaluate_with_floors(
        cfg,
        grid,
        batch_size,
        extra_floor={"controller.adaptive": np.array([1.0])},
        progress=False,
        client=client,
    )
    floor_rel = float(base_floor["mismatch_rel"])
    by_ratio = not np.isfinite(floor_rel)  # the nominal demands no response: the ratio
    rows = []
    for name in names:
        status, ratio, rel, elasticity = {}, {}, {}, {}
        for step in STEPS:
            j = where.get((name, step))
            if j is None:
                status[step] = "skipped"
                ratio[step] = rel[step] = elasticity[step] = float("nan")
                continue
            status[step] = _status(bool(summary["floor_diverged"][j]),
                                   bool(summary["start_failed"][j]),
                                   bool(summary["diverged"][j]), int(summary["overflow"][j]))
            ratio[step] = float(summary["sigma_d_ratio"][j])
            rel[step] = float(summary["mismatch_rel"][j])
            measured = status[step] == "measured"
            excess = ratio[step] if by_ratio else (rel[step] - floor_rel) / abs(step)
            elasticity[step] = excess if measured else float("nan")
        e10, e50 = _largest(elasticity, SMALL), _largest(elasticity, LARGE)
        band, basis = _band(status, e10, e50, by_ratio)
        measured = [s for s in STEPS if np.isfinite(elasticity[s])]
        worst = max(measured, key=lambda s: elasticity[s]) if measured else None
        j = where[name, worst] if worst is not None else None
        nan = float("nan")
        rows.append(
            RankRow(
                key=f"plant.{name}",
                unit=plant.params[name].unit,
                model_value=floor[f"plant.{name}"],
                absolute=floor[f"plant.{name}"] == 0.0,
                values={s: values[name, s] for s in STEPS},
                status=status,
                ratio=ratio,
                mismatch_rel=rel,
                elasticity=elasticity,
                E10=e10,
                E50=e50,
                worst=worst,
                error_adaptive=float(summary["error_max"][j]) if j is not None else nan,
                error_fixed=float(summary["error_max"][n + j]) if j is not None else nan,
                fixed_diverged=bool(summary["diverged"][n + j]) if j is not None else False,
                band=band,
                basis=basis,
            )
        )
    for name in forms:
        rows.append(_form_row(cfg, name, floor, batch_size, by_ratio, timings))
    order = {b: i for i, b in enumerate(BANDS)}
    rows.sort(key=lambda r: (order[r.band], -r.score if np.isfinite(r.score) else np.inf))
    info = {
        "floor": {k: float(v) for k, v in base_floor.items()},
        "read_on": "sigma_d_ratio" if by_ratio else "mismatch_rel",
        "wall_seconds": time.perf_counter() - start,
        "points": 2 * n,
        "compile_seconds": timings["compile_seconds"],
        "run_seconds": timings["run_seconds"],
    }
    return RankResult(cfg, rows, info)


def model_forms(config: Config) -> list[str]:
    """The registered plant types, other than the config's plant type, that can model its
    plant (``model.type``: the same inputs, outputs and relative order, and states the plant
    has), in registry order.

    **Arguments:**

    - `config`: a :class:`~fpijax.Config`.

    **Returns:**

    The plant type names, each a valid entry of ``rank(..., forms=[...])``.
    """
    from fpijax._errors import ConfigError
    from fpijax.plants import plant_types

    out = []
    for name in plant_types():
        if name == config.plant_type.name:
            continue
        try:
            load_config(config, {"model.type": name})
        except ConfigError:
            continue
        out.append(name)
    return out


def _form_names(cfg: Config, forms) -> list[str]:
    """The distinct form names, each checked as a ``model.type`` of the config's plant."""
    from fpijax._errors import ConfigError

    if cfg.model_type is not cfg.plant_type:
        raise ConfigError(
            f"model.type: got {cfg.model_type.name!r}; rank steps the plant's own parameters "
            f"with model.type = plant.type ({cfg.plant_type.name!r}); rank a form with "
            f"forms=[{cfg.model_type.name!r}]"
        )
    if isinstance(forms, str) or not all(isinstance(f, str) for f in forms):
        raise ConfigError(f"forms: got {forms!r}; allowed: a list of plant type names")
    names = list(dict.fromkeys(forms))  # one row, and one floor, per distinct form
    for name in names:
        load_config(cfg, {"model.type": name})  # refused here, naming it, if it cannot be a model
    return names


def _form_row(cfg: Config, name: str, floor: dict, batch_size: int, by_ratio: bool,
              timings: dict) -> RankRow:
    """The row of the model form ``name``: the exact plant at the model's values, controlled
    through the form, adaptive and not; E is the excess over the form's own floor."""
    from fpijax.batch._sweep import evaluate_with_floors

    form = load_config(cfg, {"model.type": name}).model_type
    shared = {f"model.{k}": cfg.model[k] for k in form.model_params if k in cfg.model}
    form_cfg = load_config(cfg, {**floor, "model.type": name, **shared})
    summary, form_timings, form_floor = evaluate_with_floors(
        form_cfg, {"controller.adaptive": np.array([1.0, 0.0])}, batch_size,
        extra_floor={"controller.adaptive": np.array([1.0])}, progress=False,
    )
    for key in ("compile_seconds", "run_seconds"):
        timings[key] = timings[key] + form_timings[key]
    status = _status(bool(summary["floor_diverged"][0]), bool(summary["start_failed"][0]),
                     bool(summary["diverged"][0]), int(summary["overflow"][0]))
    ratio = float(summary["sigma_d_ratio"][0])
    rel = float(summary["mismatch_rel"][0])
    excess = ratio if by_ratio else rel - float(form_floor["mismatch_rel"])
    e = excess if status == "measured" else float("nan")
    band, basis = _band(dict.fromkeys(STEPS, status), e, e, by_ratio)
    basis = basis.replace("E10 = ", "E = ").replace("E50 = ", "E = ")
    return RankRow(
        key=f"model.type={name}", unit="", model_value=float("nan"), absolute=False,
        values=dict.fromkeys(STEPS, float("nan")), status=dict.fromkeys(STEPS, status),
        ratio=dict.fromkeys(STEPS, ratio), mismatch_rel=dict.fromkeys(STEPS, rel),
        elasticity=dict.fromkeys(STEPS, e), E10=e, E50=e, worst=None,
        error_adaptive=float(summary["error_max"][0]), error_fixed=float(summary["error_max"][1]),
        fixed_diverged=bool(summary["diverged"][1]), band=band, basis=basis, form=True,
    )

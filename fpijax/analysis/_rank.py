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

**Model forms beside the parameters** (``forms=["arm2_no_coriolis"]``, docs/method.md). Each named
plant type is a row ``model.type=<name>``: the exact plant at the model's values, controlled
through that model form (its parameters at the config's model values where the names match,
else at the form's defaults). A form error has no relative step: its E is the excess itself,
E = mismatch_rel(form) − mismatch_rel(the form controlling itself), the same number in E10 and
E50, with the same bands. Its ratio is over that floor too. Each distinct form is one more
pair of compiled programs (the form and its floor), run once however many steps there are.

**How sure a band is** (:mod:`fpijax.analysis._rank_convergence`). E is free of D and
converges to first order in dt. ``convergence=True`` runs every step and the floor again at
dt/2 and reads the band on Richardson's E∞ = 2·E(dt/2) − E(dt), with |E(dt/2) − E(dt)| as its
error bar (the worse step taken as for E). A row is *borderline* when its deciding threshold
lies within 15 % of E10 or E50 (without convergence) or inside E∞ ± bar (with it).
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._jsonio import json_ready
from fpijax._result import Result, draw, reader
from fpijax.analysis._paper_tables import Column, PaperTable, latex, markdown, tex
from fpijax.analysis._rank_convergence import (
    NEAR,
    Convergence,
    borderline_note,
    combined_status,
    richardson,
)
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.io._writers import writer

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
    borderline: bool = False  # a threshold that decides the band lies near (see the module)
    borderline_note: str = ""  # which one, and what settles it ("" where not borderline)
    convergence: Convergence | None = None  # the steps at dt/2 and E's limit (convergence=True)

    @property
    def score(self) -> float:
        """The sort key: E10 (E10∞ with convergence), else E50, else the largest finite
        ratio."""
        conv = self.convergence
        limits = (conv.E10, conv.E50) if conv is not None else ()
        for v in (*limits, self.E10, self.E50):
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
    rank.png (:func:`write_rank`); besides them :meth:`markdown`, :meth:`latex` and
    :meth:`csv`, and :meth:`from_dict` (rank.json read back).
    """

    config: Config
    rows: list[RankRow]
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        """Whether the steps were also run at dt/2 (``rank(..., convergence=True)``)."""
        return any(r.convergence is not None for r in self.rows)

    def table(self) -> str:
        """The ranked table as text, with one line explaining each column and mark."""
        y = self.config.plant_type.unit("y")
        limits = ["E10∞ ± bar", "E50∞ ± bar"] if self.converged else []
        head = [
            "parameter",
            "unit",
            "model",
            *[f"ratio {step_label(s)}" for s in STEPS],
            "E10",
            "E50",
            *limits,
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
                    *(_limit_cells(r) if limits else []),
                    f"{_num(r.error_adaptive, '.2e')} / {fixed}",
                    _band_cell(r),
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
            "of relative error (free of D; first-order convergent in dt); errors at the step "
            "with the largest E",
            f"bands: identify precisely if {lead[0]}; can stay rough if {lead[1]}, a ±50 % step "
            f"was measured and no step {', '.join(BROKEN)}; moderate between"
            + (" (read on E10∞, E50∞)" if self.converged and not by_ratio else ""),
        ]
        if any(r.form for r in self.rows):
            legend.append(
                "model.type=<form>: a model-form error, no step: its ratio is over the form "
                "controlling itself, and E10 = E50 = its mismatch_rel excess over that floor"
            )
        notes = self.footnotes(skip=("(form)", "ratio"))
        basis = [f"{r.key.removeprefix('plant.')}: {r.band}, {r.basis}"
                 + (f"; {r.borderline_note}" if r.borderline else "") for r in self.rows]
        return "\n".join([title, fmt(head), *map(fmt, lines), *legend, *notes, "why:", *basis,
                          *self._identifiability_lines()])

    def _identifiability_lines(self) -> list[str]:
        """The "can I learn it?" block of ``rank(..., identifiability=True)`` (none else)."""
        if "_identifiability_result" not in self.info:
            return []
        from fpijax.analysis._rank_identifiability import identifiability_lines

        extra = self.info["identifiability"]["columns"]
        return identifiability_lines(extra, self.info["_identifiability_result"])

    def footnotes(self, skip=()) -> list[str]:
        """One sentence for every mark the tables of this result use (each only where a row
        uses it, naming the rows and steps), and for the columns that need one.

        **Arguments:**

        - `skip`: the marks to leave out (those the caller explains otherwise).

        **Returns:**

        The sentences, in the order of the columns.
        """
        notes = ["ratio: the σ_d ratio at each step, sigma_d max over the exact-model floor's "
                 "(the paper's reading; it scales with 1/dt, so it does not decide the band)"]
        if self.converged:
            dt = self.info.get("convergence", {}).get("dt")
            notes.append(
                "E10∞, E50∞ ± bar: Richardson's limit in dt, 2·E(dt/2) − E(dt), at the worse "
                "step, with |E(dt/2) − E(dt)| as its error bar"
                + (f" (dt/2 = {dt:g} {self.config.plant_type.unit('t')})" if dt else ""))
        for status in STATUSES[1:]:
            where = [r.key if r.form else f"{r.key.removeprefix('plant.')} {step_label(s)}"
                     for r in self.rows for s in STEPS if r.status[s] == status
                     and not (r.form and s != STEPS[0])]
            if where:
                notes.append(f"{MARKS[status]} = {status}, {STATUS_TEXT[status]}: "
                             + ", ".join(where))
        if any(r.form for r in self.rows):
            notes.append("(form): a model-form row (model.type=<form>): one measurement, no "
                         "step; its ratio is over the form controlling itself")
        if any(r.absolute for r in self.rows):
            notes.append("(abs. steps): the model value is 0, so the steps are −0.5, −0.1, "
                         "+0.1 and +0.5 in the parameter's unit")
        if any(r.fixed_diverged for r in self.rows):
            notes.append("diverged (error fixed): the run without adaptation diverged there")
        if any(not np.isfinite(v) for r in self.rows for v in (r.E10, r.E50)):
            notes.append("- = no value: no measured step of that pair")
        if any(r.borderline for r in self.rows):
            rule = ("the band's threshold lies inside E∞ ± bar" if self.converged else
                    f"E10 or E50 lies within {NEAR:.0%} of the threshold that decides the band; "
                    "rank --convergence (convergence=True) settles it")
            notes.append(f"(borderline): {rule}: "
                         + ", ".join(r.key.removeprefix("plant.") for r in self.rows
                                     if r.borderline))
        return [n for n in notes if not n.startswith(tuple(skip))]

    def paper_table(self) -> PaperTable:
        """The cells :meth:`markdown` and :meth:`latex` share: parameter, unit, model value,
        E10, E50 (E10∞, E50∞ ± bar with convergence), the σ_d ratio at each step, the errors at the
        worst step and the answer, with a footnote for every mark."""
        y = self.config.plant_type.unit("y")
        columns = [Column("parameter"), Column("unit"), Column("model", align="r"),
                   Column("E10", r"$E_{10}$", "r"),
                   Column("E50", r"$E_{50}$", "r")]
        if self.converged:
            columns += [Column("E10∞ ± bar", r"$E_{10}^{\infty}\pm$ bar", "r"),
                        Column("E50∞ ± bar", r"$E_{50}^{\infty}\pm$ bar", "r")]
        first = len(columns)
        columns += [Column(step_label(s), tex(step_label(s)), "r") for s in STEPS]
        columns += [Column(f"error adaptive / fixed ({y})",
                           rf"error adaptive / fixed ({tex(y)})", "r"), Column("answer")]
        rows = []
        for r in self.rows:
            fixed = "diverged" if r.fixed_diverged else _num(r.error_fixed, ".2e")
            model = "form" if r.form else (f"{r.model_value:g}"
                                           + (" (abs. steps)" if r.absolute else ""))
            rows.append([r.key.removeprefix("plant."), r.unit or "—", model,
                         _num(r.E10, ".3g"), _num(r.E50, ".3g"),
                         *(_limit_cells(r) if self.converged else []), *_cells(r),
                         f"{_num(r.error_adaptive, '.2e')} / {fixed}", _band_cell(r)])
        groups = [("σ_d ratio at", r"$\sigma_d$ ratio at step", first, first + len(STEPS) - 1)]
        caption = (f"Which parameters of the {self.config.plant_type.name} model must be "
                   f"identified precisely ('{self.config.name}')")
        return PaperTable(columns, rows, groups, self.footnotes(), caption,
                          label=f"tab:rank-{self.config.name}")

    def markdown(self) -> str:
        """The ranked table as Markdown (for a report or a README): E10, E50, the σ_d ratio
        per step (marked as in :meth:`table`), the errors at the worst step and the answer,
        then a footnote for every mark."""
        return markdown(self.paper_table())

    def latex(self) -> str:
        """The ranked table as LaTeX for a paper: a ``table`` float with a booktabs tabular
        (``\\usepackage{booktabs}``), the same cells and footnotes as :meth:`markdown`."""
        return latex(self.paper_table())

    def to_dict(self) -> dict:
        """Plain data (NaN as None): the config, the steps, the thresholds, the floor, per
        row its steps, E10, E50, errors, band, borderline and (with convergence) its steps at
        dt/2 and E's limit; the footnotes, the timings and the provenance. What rank.json
        holds; :meth:`from_dict` reads it back."""
        info = self.info
        return json_ready(
            {
                "config": self.config.to_dict(),
                "steps": list(STEPS),
                "thresholds": {"E10_precise": PRECISE, "E50_rough": ROUGH,
                               "ratio_precise_fallback": PRECISE_RATIO,
                               "ratio_rough_fallback": ROUGH_RATIO,
                               "borderline_within": NEAR},
                "floor": info.get("floor"),
                "read_on": info.get("read_on"),
                "rows": [_row_dict(r) for r in self.rows],
                "footnotes": self.footnotes(),
                "convergence": info.get("convergence"),
                "points": info.get("points"),
                "wall_seconds": info.get("wall_seconds"),
                "plain_seconds": info.get("plain_seconds"),
                "compile_seconds": info.get("compile_seconds"),
                "run_seconds": info.get("run_seconds"),
                "provenance": info.get("provenance"),
                # rank(..., identifiability=True): sd, worst partner, learnable per row
                "identifiability": identifiability_json(info.get("identifiability")),
            }
        )

    @classmethod
    def from_dict(cls, data: dict) -> RankResult:
        """A result from :meth:`to_dict`'s data (rank.json): the config is validated again,
        so a file that does not hold a config fpijax accepts is refused.

        **Arguments:**

        - `data`: the mapping :meth:`to_dict` returned (None read as NaN).

        **Returns:**

        The :class:`RankResult`, its ``table()``, ``markdown()`` and ``latex()`` as before.
        """
        config = load_config(data["config"])
        info = {k: data.get(k) for k in ("floor", "read_on", "convergence", "points",
                                         "wall_seconds", "plain_seconds", "compile_seconds",
                                         "run_seconds", "provenance")}
        return cls(config, [_row_from_dict(r) for r in data["rows"]],
                   {k: v for k, v in info.items() if v is not None})

    def csv(self) -> str:
        """One row per parameter: per step the ratio, mismatch_rel and status; E10, E50, the
        errors, the band and what it rests on; borderline and its note; E10∞, E50∞ and their
        bars (empty without convergence). Statuses are words here, so no mark needs a note."""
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
                "borderline",
                "borderline_note",
                "E10_inf",
                "E10_inf_bar",
                "E50_inf",
                "E50_inf_bar",
            ]
        )
        columns = {"sigma_d_ratio": "ratio", "mismatch_rel": "mismatch_rel", "status": "status"}
        for r in self.rows:
            conv = r.convergence
            limits = ([conv.E10, conv.E10_bar, conv.E50, conv.E50_bar] if conv is not None
                      else [""] * 4)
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
                    r.borderline,
                    r.borderline_note,
                    *limits,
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


def _row_dict(r: RankRow) -> dict:
    """One row of rank.json."""
    return {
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
        "borderline": r.borderline,
        "borderline_note": r.borderline_note,
        "convergence": r.convergence.to_dict() if r.convergence is not None else None,
    }


def _row_from_dict(d: dict) -> RankRow:
    """The inverse of :func:`_row_dict` (None read as NaN)."""
    num = lambda v: float("nan") if v is None else float(v)  # noqa: E731
    steps = {float(s): v for s, v in d["steps"].items()}
    per = lambda k, f=num: {s: f(v[k]) for s, v in steps.items()}  # noqa: E731
    conv = d.get("convergence")
    return RankRow(
        key=d["parameter"], unit=d["unit"], model_value=num(d["model_value"]),
        absolute=bool(d["absolute_steps"]), values=per("plant_value"),
        status=per("status", str), ratio=per("sigma_d_ratio"),
        mismatch_rel=per("mismatch_rel"), elasticity=per("elasticity"),
        E10=num(d["E10"]), E50=num(d["E50"]),
        worst=None if d["worst_step"] is None else float(d["worst_step"]),
        error_adaptive=num(d["error_max_adaptive"]), error_fixed=num(d["error_max_fixed"]),
        fixed_diverged=bool(d["fixed_diverged"]), band=d["band"], basis=d["basis"],
        form=bool(d["form"]), borderline=bool(d.get("borderline", False)),
        borderline_note=d.get("borderline_note", ""),
        convergence=Convergence.from_dict(conv) if conv else None,
    )


@writer(RankResult, "rank")
def write_rank(result: RankResult):
    """The files of a ranked table (:meth:`RankResult.save` writes them): rank.csv
    (:meth:`RankResult.csv`), rank.png (:meth:`RankResult.plot`), then rank.json
    (:meth:`RankResult.to_dict`)."""
    files = {"rank.csv": result.csv(), "rank.json": result.to_dict()}
    return files, lambda: {"rank": result.plot()[0].figure}


def identifiability_json(block):
    """The identifiability columns for rank.json (∞ as 'inf'), or None without them."""
    if block is None:
        return None
    inf = lambda x: "inf" if x == float("inf") else x  # noqa: E731
    columns = {k: {**c, "sd": inf(c["sd"])} for k, c in block["columns"].items()}
    return {**block, "columns": columns}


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


def _limit_cells(r: RankRow) -> list[str]:
    """'E10∞ ± bar' and 'E50∞ ± bar' of a row ('-' where no step was measured at both dt)."""
    conv = r.convergence
    if conv is None:
        return ["-", "-"]
    return [f"{conv.E10:.3g} ± {conv.E10_bar:.2g}" if np.isfinite(conv.E10) else "-",
            f"{conv.E50:.3g} ± {conv.E50_bar:.2g}" if np.isfinite(conv.E50) else "-"]


def _band_cell(r: RankRow) -> str:
    return f"{r.band} (borderline)" if r.borderline else r.band


@reader(RankResult)
def read_rank(path: str | Path) -> RankResult:
    """A :class:`RankResult` from a rank directory's rank.json (:meth:`RankResult.from_dict`).

    **Arguments:**

    - `path`: the directory ``fpijax rank`` or ``RankResult.save`` wrote.

    **Returns:**

    The :class:`RankResult`. A missing, linked or damaged rank.json is a ResultsError.
    """
    from fpijax._errors import ConfigError, ResultsError
    from fpijax.io._reading import entry_kind
    from fpijax.io._results import json_object

    path = Path(path)
    if entry_kind(path, "rank.json") != "file":
        raise ResultsError(f"{path}: no rank.json (a file fpijax wrote); not a rank directory")
    data = json_object(path, "rank.json", 64 << 20)  # the checks load() makes of its JSON
    try:
        return RankResult.from_dict(data)
    except (ConfigError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ResultsError(f"{path}/rank.json: not a rank result fpijax wrote "
                           f"({type(exc).__name__})") from None


def rank(config=None, *, batch_size: int | None = None, forms=(), convergence: bool = False,
         identifiability: bool = False, client=None,
         **overrides) -> RankResult:
    """Rank the config's plant parameters by how much a model error in each matters.

    The module docstring gives the steps, statuses and bands.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` (None: the defaults).
    - `batch_size`: points per compiled call (default the sweep's).
    - `forms`: model forms to rank beside the parameters, one row each: plant type names
      or :class:`~fpijax.Plant` declarations, as ``model.type`` takes them;
      :func:`model_forms` lists the registered ones that can model the plant.
    - `convergence`: also run every step and the floor at dt/2 and read the bands on E's
      Richardson limit E∞ with its error bar (measured: 1.6× to 1.8× the wall time of a
      plain rank where compiling dominates, 2.4× to 3.1× the simulation time; ``info``
      holds ``plain_seconds`` and ``wall_seconds``).
    - `identifiability`: also say, per row, whether the exact-model experiment can learn the
      parameter (sd, worst partner γ, learnable, one sentence: :func:`fpijax.identifiability`).
    - `client`: a ``distributed.Client``: the closed loops run as tasks on its cluster
      (``fpijax[dask]``), bitwise as in this process; None runs them here.
    - `**overrides`: dotted keys as ``section__key=value``, as in :func:`fpijax.run`.

    **Returns:**

    A :class:`RankResult`, most significant row first (``table()``, ``to_dict()``,
    ``csv()``, ``markdown()``, ``latex()``, ``plot()``, ``save(out)``).
    """
    from fpijax.analysis._provenance import provenance
    from fpijax.batch._sweep import DEFAULT_BATCH

    batch_size = DEFAULT_BATCH if batch_size is None else batch_size
    start = time.perf_counter()
    cfg = load_config(config, normalize_overrides(overrides))
    forms = _form_names(cfg, forms)
    rows, info = _measure_rows(cfg, forms, batch_size, client)
    info["plain_seconds"] = time.perf_counter() - start
    if convergence:
        _converge(rows, info, cfg, forms, batch_size, client)
    _mark_borderline(rows, info["read_on"] == "sigma_d_ratio")
    order = {b: i for i, b in enumerate(BANDS)}
    rows.sort(key=lambda r: (order[r.band], -r.score if np.isfinite(r.score) else np.inf))
    info["wall_seconds"] = time.perf_counter() - start
    info["provenance"] = provenance(cfg, wall_seconds=info["wall_seconds"],
                                    compile_seconds=info["compile_seconds"],
                                    run_seconds=info["run_seconds"])
    result = RankResult(cfg, rows, info)
    if identifiability:
        from fpijax.analysis._rank_identifiability import attach

        attach(result)
    return result


def _measure_rows(cfg: Config, forms: list, batch_size: int,
                  client=None) -> tuple[list[RankRow], dict]:
    """Every parameter's steps and every form at the config's dt, in one batched call (and a
    pair per form): the rows in declaration order, then the forms, unsorted; and ``info``."""
    from fpijax.batch._sweep import evaluate_with_floors, model_value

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
    rows = [_parameter_row(plant, name, floor, values, where, summary, n, floor_rel, by_ratio)
            for name in names]
    for form in forms:
        rows.append(_form_row(cfg, form, floor, batch_size, by_ratio, timings))
    info = {
        "floor": {k: float(v) for k, v in base_floor.items()},
        "read_on": "sigma_d_ratio" if by_ratio else "mismatch_rel",
        "points": 2 * n,
        "compile_seconds": timings["compile_seconds"],
        "run_seconds": timings["run_seconds"],
    }
    return rows, info


def _parameter_row(plant, name: str, floor: dict, values: dict, where: dict, summary: dict,
                   n: int, floor_rel: float, by_ratio: bool) -> RankRow:
    """One parameter's row from the batched summaries (adaptive at ``j``, fixed at ``n + j``)."""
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
    return RankRow(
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


def _converge(rows: list[RankRow], info: dict, cfg: Config, forms: list, batch_size: int,
              client=None):
    """Measure every row again at dt/2, attach each row's :class:`Convergence` and read its
    band on E∞ (not where the band rests on the ratio, which has no limit in dt)."""
    t0 = time.perf_counter()
    dt = cfg.simulation.dt / 2.0
    # controller.start counts cycles: twice as many keep the adaptation's start time.
    half_cfg = load_config(cfg, {"simulation.dt": dt,
                                 "controller.start": 2 * int(cfg.controller.start)})
    half_rows, half_info = _measure_rows(half_cfg, forms, batch_size, client)
    by_ratio = info["read_on"] == "sigma_d_ratio"
    for row, half in zip(rows, half_rows):
        full = dict.fromkeys(STEPS, float("nan")) if by_ratio else row.elasticity
        row.convergence = richardson(dt, full, half.status, half.elasticity, SMALL, LARGE)
        if by_ratio:
            continue
        status = combined_status(row.status, half.status)
        band, basis = _band(status, row.convergence.E10, row.convergence.E50, False)
        if row.form:
            basis = basis.replace("E10 = ", "E∞ = ").replace("E50 = ", "E∞ = ")
        row.band = band
        row.basis = basis.replace("E10 = ", "E10∞ = ").replace("E50 = ", "E50∞ = ")
    info["convergence"] = {
        "dt": dt,
        "seconds": time.perf_counter() - t0,
        "compile_seconds": half_info["compile_seconds"],
        "run_seconds": half_info["run_seconds"],
        "points": half_info["points"],
        "floor": half_info["floor"],
    }
    info["compile_seconds"] += half_info["compile_seconds"]
    info["run_seconds"] += half_info["run_seconds"]


def _mark_borderline(rows: list[RankRow], by_ratio: bool) -> None:
    """Set each row's ``borderline`` and its note (the rules of
    :mod:`fpijax.analysis._rank_convergence`)."""
    thresholds = (PRECISE_RATIO, ROUGH_RATIO) if by_ratio else (PRECISE, ROUGH)
    for r in rows:
        if r.band == BANDS[3]:
            continue
        conv = r.convergence if not by_ratio else None
        status = combined_status(r.status, conv.status) if conv is not None else r.status
        e10, e50 = (conv.E10, conv.E50) if conv is not None else (r.E10, r.E50)
        note = borderline_note(
            e10=e10, e50=e50, bars=(conv.E10_bar, conv.E50_bar) if conv is not None else None,
            broken=any(st in BROKEN for st in status.values()), thresholds=thresholds,
            name="ratio" if by_ratio else "E",
        )
        r.borderline, r.borderline_note = bool(note), note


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


def _form_names(cfg: Config, forms) -> list:
    """The distinct forms (names or :class:`~fpijax.Plant` declarations, as ``model.type``
    takes them), each checked as a ``model.type`` of the config's plant."""
    from fpijax._errors import ConfigError
    from fpijax._plant import Plant

    if cfg.model_type is not cfg.plant_type:
        raise ConfigError(
            f"model.type: got {cfg.model_type.name!r}; rank steps the plant's own parameters "
            f"with model.type = plant.type ({cfg.plant_type.name!r}); rank a form with "
            f"forms=[{cfg.model_type.name!r}]"
        )
    if isinstance(forms, (str, Plant)) or not all(isinstance(f, (str, Plant)) for f in forms):
        raise ConfigError(f"forms: got {forms!r}; allowed: a list of plant type names or "
                          "fpijax.Plant declarations")
    distinct = {}  # one row, and one floor, per distinct form (by its name)
    for form in forms:
        # refused here, naming it, if it cannot be a model
        declared = load_config(cfg, {"model.type": form}).model_type
        distinct.setdefault(declared.name, form)
    return list(distinct.values())


def _form_row(cfg: Config, name, floor: dict, batch_size: int, by_ratio: bool,
              timings: dict) -> RankRow:
    """The row of the model form ``name`` (a plant type name or a Plant): the exact plant at
    the model's values, controlled through the form, adaptive and not; E is the excess over
    the form's own floor."""
    from fpijax.batch._sweep import evaluate_with_floors

    form = load_config(cfg, {"model.type": name}).model_type
    shared = {f"model.{k}": cfg.model[k] for k in form.model_params if k in cfg.model}
    form_cfg = load_config(cfg, {**floor, "model.type": form, **shared})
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
        key=f"model.type={form.name}", unit="", model_value=float("nan"), absolute=False,
        values=dict.fromkeys(STEPS, float("nan")), status=dict.fromkeys(STEPS, status),
        ratio=dict.fromkeys(STEPS, ratio), mismatch_rel=dict.fromkeys(STEPS, rel),
        elasticity=dict.fromkeys(STEPS, e), E10=e, E50=e, worst=None,
        error_adaptive=float(summary["error_max"][0]), error_fixed=float(summary["error_max"][1]),
        fixed_diverged=bool(summary["diverged"][1]), band=band, basis=basis, form=True,
    )

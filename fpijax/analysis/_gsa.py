"""``fpijax.analysis._gsa``: global (variance-based) sensitivity of the summaries, with SALib.

The ``gsa:`` section names the parameter ranges, the method and the sample count::

    gsa:
      method: sobol            # sobol (default) | morris
      samples: 1024            # Sobol: N base samples (a power of 2), N·(D+2) runs;
                               # Morris: N trajectories, N·(D+1) runs
      params:
        plant.m1: {relative: [0.7, 1.3]}   # factors × the config's value
        plant.b1: {range: [0.0, 0.3]}      # absolute bounds (for keys whose value is 0)
      outputs: [sigma_d_ratio, sigma_q_ratio, error_max]   # the default
      seed: 0
      confidence: 0.95         # level of the bootstrap confidence intervals
      resamples: 100           # bootstrap resamples
      second_order: false      # Sobol second-order indices (N·(2D+2) runs)
      levels: 4                # Morris grid levels
      oat_points: 9            # one-at-a-time lines for the ranking check (0: none)
      batch_size: 1024         # points per vmapped chunk

The keys are any continuous numeric keys of the config's plant type (``plant.k3`` for
duffing, ``plant.p3`` or ``model.p3`` for bergman; see ``fpijax keys --plant TYPE``); the
outputs are in their units for that plant (the errors in its output unit, the force in its
input unit, the angles in rad, the ratios dimensionless). Each parameter is sampled
uniformly over its range. All samples run through
:func:`fpijax.batch._sweep.evaluate_with_floors`, the sweep's vmapped-chunk engine (one
compile), with each sample's exact-model floor run in the same call, so the outputs include
the significance ratios of docs/method.md (``sigma_d_ratio``, ``sigma_q_ratio``), which the
defaults read first. Over ``plant.*`` keys alone every sample shares one floor, and a
ratio's indices equal its raw angle's; over ``model.*`` keys the floor moves with the
sample and they differ.

The chart keeps one parameter order in every panel (the ranking of the first output), and
each bar's label carries the parameter's sampled range in its unit.

Besides the indices, the result holds a one-at-a-time (OAT) check: for each parameter, the
spread (max − min) of each output along a line through the config's point over the same
range, the others held at the config's values; ``ranking_agrees`` says whether the total
Sobol indices (Morris: μ*) rank the parameters as the OAT spreads do.

SALib is an optional extra: ``pip install "fpijax[gsa]"``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ConfigError, refuse
from fpijax._jsonio import json_ready
from fpijax._names import RATIO_NAMES, REAL_SUMMARIES
from fpijax._result import Result, draw
from fpijax._units import summary_unit
from fpijax.batch._grid import varied_key
from fpijax.config._build import refuse_unknown_keys
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._points import check_value
from fpijax.io._writers import writer

METHODS = ("sobol", "morris")
# The flags and counts are no output for variance analysis; the ratios are (docs/method.md).
OUTPUTS = (*RATIO_NAMES, *REAL_SUMMARIES)
DEFAULT_OUTPUTS = ("sigma_d_ratio", "sigma_q_ratio", "error_max")
FIELDS = (
    "method",
    "samples",
    "params",
    "outputs",
    "seed",
    "confidence",
    "resamples",
    "second_order",
    "levels",
    "oat_points",
    "batch_size",
)
# OAT spreads further apart than this factor count as a clear ordering (see ranking_agrees).
SEPARATION = 2.0
INSTALL_HINT = 'fpijax gsa needs SALib, an optional extra: pip install "fpijax[gsa]"'


def require_salib():
    """Import SALib, or raise ConfigError with the install command (the CLI exits 2)."""
    try:
        import SALib  # noqa: F401
    except ImportError:
        raise ConfigError(f"gsa: {INSTALL_HINT}") from None


@dataclass(frozen=True)
class GSASpec:
    """The validated ``gsa:`` section. ``bounds[key]`` = (low, high) in the key's units."""

    bounds: dict[str, tuple[float, float]]
    method: str = "sobol"
    samples: int = 1024
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    seed: int = 0
    confidence: float = 0.95
    resamples: int = 100
    second_order: bool = False
    levels: int = 4
    oat_points: int = 9
    batch_size: int = 1024

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(self.bounds)

    @property
    def evaluations(self) -> int:
        d = len(self.bounds)
        if self.method == "morris":
            return self.samples * (d + 1)
        return self.samples * (2 * d + 2 if self.second_order else d + 2)

    def problem(self) -> dict:
        return {
            "num_vars": len(self.bounds),
            "names": list(self.bounds),
            "bounds": [list(b) for b in self.bounds.values()],
        }

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "samples": self.samples,
            "params": {k: list(v) for k, v in self.bounds.items()},
            "outputs": list(self.outputs),
            "seed": self.seed,
            "confidence": self.confidence,
            "resamples": self.resamples,
            "second_order": self.second_order,
            "levels": self.levels,
            "oat_points": self.oat_points,
            "batch_size": self.batch_size,
            "evaluations": self.evaluations,
        }



def _integer(key, value, lo, hi=None):
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or value < lo
        or (hi is not None and value > hi)
    ):
        refuse(f"gsa.{key}", value, f"an integer >= {lo}" + (f" and <= {hi}" if hi else ""))
    return value


def _pair(key, value):
    if (
        not isinstance(value, list)
        or len(value) != 2
        or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            for v in value
        )
    ):
        refuse(f"gsa.{key}", value, "[low, high], two finite numbers")
    lo, hi = map(float, value)
    if not lo < hi:
        refuse(f"gsa.{key}", value, "[low, high] with low < high")
    return lo, hi


def _bounds(config: Config, key: Any, spec: Any) -> tuple[float, float]:
    where = f"params.{key}"
    # Continuous keys only: vector keys (Lambda, an m > 1 plant's nominal) hold several values.
    varied_key(key, config, "gsa.params", kinds=("float",))
    if (
        not isinstance(spec, Mapping)
        or len(spec) != 1
        or next(iter(spec)) not in ("relative", "range")
    ):
        refuse(
            f"gsa.{where}", spec, "{relative: [low factor, high factor]} or {range: [low, high]}"
        )
    form, value = next(iter(spec.items()))
    lo, hi = _pair(f"{where}.{form}", value)
    if form == "relative":
        base = float(config.get(key))
        if base == 0.0:
            refuse(
                f"gsa.{where}",
                spec,
                f"range: [low, high]; {key} is 0 in this config, so a "
                "relative range would be empty",
            )
        lo, hi = sorted((lo * base, hi * base))
    for v in (lo, hi):
        try:
            check_value(key, v, config)
        except ConfigError as exc:
            raise ConfigError(f"gsa.{where}: bound {v!r} out of range for {exc}") from None
    return lo, hi


def parse_gsa(config: Config) -> GSASpec:
    """The config's ``gsa:`` section → :class:`GSASpec` (refused before any computation)."""
    raw = config.gsa
    if not raw:
        raise ConfigError(
            "gsa: the config has no gsa section (or it is empty); allowed: a "
            "mapping such as {params: {plant.m2: {relative: [0.7, 1.3]}}}"
        )
    refuse_unknown_keys("gsa", raw, FIELDS)
    params = raw.get("params")
    if not isinstance(params, Mapping) or len(params) < 2:
        refuse(
            "gsa.params",
            params,
            "a mapping of at least two keys to their ranges, e.g. "
            "{plant.m1: {relative: [0.7, 1.3]}, plant.b1: {range: [0.0, 0.3]}}",
        )
    bounds = {str(k): _bounds(config, k, v) for k, v in params.items()}
    method = raw.get("method", "sobol")
    if method not in METHODS:
        refuse("gsa.method", method, ", ".join(METHODS))
    default_samples = 1024 if method == "sobol" else 64
    samples = _integer("samples", raw.get("samples", default_samples), 2, 2**20)
    if method == "sobol" and samples & (samples - 1):
        refuse(
            "gsa.samples",
            samples,
            "a power of 2 for Sobol (its sequence is balanced only then), e.g. 256, 512, 1024",
        )
    outputs = raw.get("outputs", list(DEFAULT_OUTPUTS))
    if isinstance(outputs, str):
        outputs = [outputs]
    if not isinstance(outputs, list) or not outputs or any(o not in OUTPUTS for o in outputs):
        refuse("gsa.outputs", outputs, "a list of summaries from " + ", ".join(OUTPUTS))
    confidence = raw.get("confidence", 0.95)
    if (
        isinstance(confidence, bool)
        or not isinstance(confidence, (int, float))
        or not (0 < confidence < 1)
    ):
        refuse("gsa.confidence", confidence, "a number in (0, 1), e.g. 0.95")
    second = raw.get("second_order", False)
    if not isinstance(second, bool):
        refuse("gsa.second_order", second, "true or false")
    levels = _integer("levels", raw.get("levels", 4), 2, 100)
    if levels % 2:
        refuse("gsa.levels", levels, "an even integer >= 2 (Morris)")
    return GSASpec(
        bounds=bounds,
        method=method,
        samples=samples,
        outputs=tuple(dict.fromkeys(outputs)),
        seed=_integer("seed", raw.get("seed", 0), 0),
        confidence=float(confidence),
        resamples=_integer("resamples", raw.get("resamples", 100), 10, 100_000),
        second_order=second,
        levels=levels,
        oat_points=_integer("oat_points", raw.get("oat_points", 9), 0, 10_000),
        batch_size=_integer("batch_size", raw.get("batch_size", 1024), 1),
    )


# ---------------------------------------------------------------------------------------
# Sampling, evaluation, analysis
# ---------------------------------------------------------------------------------------


def sample(spec: GSASpec) -> np.ndarray:
    """The SALib sample matrix, shape (evaluations, D), in the keys' own units."""
    problem = spec.problem()
    if spec.method == "sobol":
        from SALib.sample import sobol

        return sobol.sample(
            problem, spec.samples, calc_second_order=spec.second_order, seed=spec.seed
        )
    from SALib.sample import morris

    return morris.sample(problem, spec.samples, num_levels=spec.levels, seed=spec.seed)


def analyze(spec: GSASpec, X: np.ndarray, y: np.ndarray) -> dict[str, dict[str, float]]:
    """Indices per key for one output: Sobol S1, S1_conf, ST, ST_conf (conf = half-width of
    the ``confidence`` interval); Morris mu, mu_star, mu_star_conf, sigma."""
    problem = spec.problem()
    if spec.method == "sobol":
        from SALib.analyze import sobol

        res = sobol.analyze(
            problem,
            y,
            calc_second_order=spec.second_order,
            num_resamples=spec.resamples,
            conf_level=spec.confidence,
            seed=spec.seed,
        )
        names = ("S1", "S1_conf", "ST", "ST_conf")
    else:
        from SALib.analyze import morris

        res = morris.analyze(
            problem,
            X,
            y,
            num_resamples=spec.resamples,
            conf_level=spec.confidence,
            num_levels=spec.levels,
            seed=spec.seed,
        )
        names = ("mu", "mu_star", "mu_star_conf", "sigma")
    return {k: {n: float(np.asarray(res[n])[i]) for n in names} for i, k in enumerate(spec.keys)}


def oat_lines(config: Config, spec: GSASpec) -> dict[str, np.ndarray]:
    """Points of the one-at-a-time lines: for each key, ``oat_points`` values over its range
    with every other key at the config's value. Shape (D·oat_points,) per key."""
    n = spec.oat_points
    base = {k: float(config.get(k)) for k in spec.keys}
    out = {k: np.full(n * len(spec.keys), base[k]) for k in spec.keys}
    for i, (k, (lo, hi)) in enumerate(spec.bounds.items()):
        out[k][i * n : (i + 1) * n] = np.linspace(lo, hi, n)
    return out


def rank(scores: Mapping[str, float]) -> list[str]:
    """Keys by score, largest first."""
    return [k for k, _ in sorted(scores.items(), key=lambda kv: -kv[1])]


@dataclass
class GSAResult(Result):
    """A finished global sensitivity analysis.

    The result protocol (:class:`fpijax._result.Result`): :meth:`table`, :meth:`to_dict`,
    :meth:`plot` and ``save(out, force=False)``, which writes gsa.json, gsa.png and
    samples.npz (:func:`write_gsa`).

    ``indices[output][key]`` holds the method's indices (Sobol: S1, S1_conf, ST, ST_conf;
    Morris: mu, mu_star, mu_star_conf, sigma); ``X`` (evaluations, D) the samples and
    ``Y[output]`` (evaluations,) the summaries there; ``oat[output][key]`` the spread of the
    output along the key's one-at-a-time line.
    """

    config: Config
    spec: GSASpec
    X: np.ndarray = field(repr=False)
    Y: dict[str, np.ndarray] = field(repr=False)
    indices: dict[str, dict[str, dict[str, float]]]
    oat: dict[str, dict[str, float]] = field(default_factory=dict)
    diverged: int = 0
    skipped: dict[str, str] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def score_name(self) -> str:
        return "ST" if self.spec.method == "sobol" else "mu_star"

    def ranking(self, output: str | None = None) -> list[str]:
        """Keys by total index (Sobol ST; Morris μ*), largest first."""
        output = output or next(iter(self.indices))
        return rank({k: v[self.score_name] for k, v in self.indices[output].items()})

    def oat_ranking(self, output: str | None = None) -> list[str]:
        output = output or next(iter(self.indices))
        return rank(self.oat[output])

    def ranking_agrees(self, output: str | None = None) -> bool | None:
        """Whether the GSA ranking agrees with the one-at-a-time ranking (None without OAT).

        They disagree when some pair is ordered oppositely by both, clearly: the OAT
        spreads more than ``SEPARATION``× apart, and the total indices (Sobol ST, Morris μ*)
        apart by more than their two confidence half-widths together. A pair that either
        finds about equal is a tie (m1 and m2 act alike on short runs; effects that come
        from interactions with other keys show globally but not on the OAT line).
        """
        output = output or next(iter(self.indices))
        if output not in self.oat:
            return None
        spread = self.oat[output]
        idx = self.indices[output]
        score, conf = self.score_name, self.score_name + "_conf"
        for a in spread:
            for b in spread:
                if spread[a] > SEPARATION * spread[b] and (
                    idx[b][score] - idx[b][conf] > idx[a][score] + idx[a][conf]
                ):
                    return False
        return True

    def table(self, output: str | None = None) -> str:
        """The indices per output (or the one named), ranked, with the OAT check."""
        outputs = [output] if output else list(self.indices)
        width = max(len(k) for k in self.spec.keys)
        lines = []
        for out in outputs:
            idx = self.indices[out]
            unit = summary_unit(out, self.config.plant_type) or "-"
            lines.append(
                f"{out} ({unit}), ranked by {self.score_name}"
                + (" (OAT spread in its unit)" if unit != "-" else "")
                + ":"
            )
            if self.spec.method == "sobol":
                lines.append(
                    f"  {'parameter':<{width}}  {'S1':>9} {'± conf':>8}  "
                    f"{'ST':>9} {'± conf':>8}  {'OAT spread':>11}  range"
                )
            else:
                lines.append(
                    f"  {'parameter':<{width}}  {'mu*':>10} {'± conf':>9}  "
                    f"{'sigma':>10}  {'OAT spread':>11}  range"
                )
            for k in self.ranking(out):
                v = idx[k]
                lo, hi = self.spec.bounds[k]
                unit = self.config.unit(k)
                spread = self.oat.get(out, {}).get(k, float("nan"))
                if self.spec.method == "sobol":
                    lines.append(
                        f"  {k:<{width}}  {v['S1']:>9.4f} {v['S1_conf']:>8.4f}  "
                        f"{v['ST']:>9.4f} {v['ST_conf']:>8.4f}  {spread:>11.3e}  "
                        f"[{lo:g}, {hi:g}] {unit}".rstrip()
                    )
                else:
                    lines.append(
                        f"  {k:<{width}}  {v['mu_star']:>10.3e} "
                        f"{v['mu_star_conf']:>9.2e}  {v['sigma']:>10.3e}  "
                        f"{spread:>11.3e}  [{lo:g}, {hi:g}] {unit}".rstrip()
                    )
            agrees = self.ranking_agrees(out)
            if agrees is not None:
                lines.append(
                    f"  one-at-a-time ranking: {', '.join(self.oat_ranking(out))} "
                    f"({'agrees' if agrees else 'differs'})"
                )
        for out, why in self.skipped.items():
            lines.append(f"{out}: not analysed ({why})")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data (NaN as None): the spec, the indices, the rankings and the OAT check;
        what gsa.json holds (the samples go to samples.npz)."""
        return json_ready({
            "method": self.spec.method,
            "spec": self.spec.to_dict(),
            "indices": self.indices,
            "ranking": {o: self.ranking(o) for o in self.indices},
            "oat": self.oat,
            "oat_ranking": {o: self.oat_ranking(o) for o in self.oat if o in self.indices},
            "ranking_agrees": {o: self.ranking_agrees(o) for o in self.indices},
            "diverged_samples": self.diverged,
            "skipped_outputs": self.skipped,
            "point": self.config.to_dict(),
            "timings": self.timings,
        })

    def plot(self, output: str | None = None, ax=None):
        """Bar chart of the indices with their confidence intervals: one panel per output,
        or the one named on ``ax`` (drawn by :func:`fpijax.plots.plot_gsa`).

        **Arguments:**

        - `output`: a single output's panel (default: one panel per output).
        - `ax`: the axes of a single panel (the first output's, unless `output`).

        **Returns:**

        The axes of the single panel, or the Figure of all panels.
        """
        return draw(self, output=output, ax=ax)

    def repeats(self) -> dict[str, str]:
        """{σ_q output: σ_d output} where σ_q's indices repeat σ_d's: every key's score
        within the two confidence half-widths of the other's (the maps' rule: σ_q is shown
        only where it adds information)."""
        pairs = (("sigma_q_ratio", "sigma_d_ratio"), ("sigma_q_max", "sigma_d_max"))
        pairs += (("sigma_q_rms", "sigma_d_rms"),)
        score, conf = self.score_name, self.score_name + "_conf"
        out = {}
        for q, d in pairs:
            if q in self.indices and d in self.indices:
                a, b = self.indices[q], self.indices[d]
                if all(abs(a[k][score] - b[k][score]) <= a[k][conf] + b[k][conf] for k in a):
                    out[q] = d
        return out

    def panels(self) -> list[str]:
        """The outputs the chart shows: all analysed ones but a σ_q that repeats σ_d."""
        return [o for o in self.indices if o not in self.repeats()]


@writer(GSAResult, "gsa")
def write_gsa(result: GSAResult):
    """The files of a gsa result (:meth:`GSAResult.save` writes them): samples.npz (X and
    the outputs), gsa.png (:meth:`GSAResult.plot`), then gsa.json (:meth:`GSAResult.to_dict`)."""
    samples = {"X": result.X, "keys": np.array(result.spec.keys), **result.Y}
    return {"samples.npz": samples, "gsa.json": result.to_dict()}, lambda: {"gsa": result.plot()}


def parameter_order(result: GSAResult) -> list[str]:
    """The one order every panel uses: the ranking of the first analysed output."""
    return result.ranking(next(iter(result.indices)))


def gsa(
    config: str | Path | Mapping | Config | None = None, *, progress: bool = False, **overrides
) -> GSAResult:
    """Run the config's ``gsa:`` analysis (the module docstring gives the section).

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` with a ``gsa:`` section.
    - `progress`: print the progress of the runs on stderr.
    - `**overrides`: dotted keys as ``section__key=value``, as in :func:`fpijax.run`;
      ``gsa__samples=256`` changes the sample count.

    **Returns:**

    A :class:`GSAResult` (``indices``, ``X``, ``Y``, ``oat``; ``table()``, ``ranking()``,
    ``plot()``, ``save(out)``).
    """
    cfg = load_config(config, normalize_overrides(overrides))
    spec = parse_gsa(cfg)
    require_salib()
    from fpijax.batch._sweep import evaluate_with_floors

    t0 = time.perf_counter()
    X = sample(spec)
    values = {k: X[:, i] for i, k in enumerate(spec.keys)}
    n_gsa = X.shape[0]
    if spec.oat_points:
        oat = oat_lines(cfg, spec)
        values = {k: np.concatenate([values[k], oat[k]]) for k in spec.keys}
    summaries, timings, _ = evaluate_with_floors(
        cfg, values, spec.batch_size, progress=progress, label="gsa"
    )
    Y = {o: np.asarray(summaries[o][:n_gsa], dtype=float) for o in spec.outputs}
    diverged = int(np.sum(summaries["diverged"][:n_gsa]))
    indices, skipped = {}, {}
    for o in spec.outputs:
        if not np.all(np.isfinite(Y[o])):
            skipped[o] = f"{int(np.sum(~np.isfinite(Y[o])))} samples are not finite"
            continue
        if np.ptp(Y[o]) == 0:
            skipped[o] = "constant over the samples"
            continue
        indices[o] = analyze(spec, X, Y[o])
    oat_spread = {}
    if spec.oat_points:
        n = spec.oat_points
        for o in indices:
            y = np.asarray(summaries[o][n_gsa:], dtype=float).reshape(len(spec.keys), n)
            oat_spread[o] = {k: float(np.ptp(y[i])) for i, k in enumerate(spec.keys)}
    if not indices:
        raise ConfigError(
            "gsa.outputs: none of " + ", ".join(spec.outputs) + " could be "
            "analysed (" + "; ".join(f"{o}: {w}" for o, w in skipped.items()) + ")"
        )
    wall = time.perf_counter() - t0
    timings = {
        **timings,
        "wall_seconds": wall,
        "evaluations": int(X.shape[0]),
        "oat_evaluations": len(spec.keys) * spec.oat_points,
        "cycles": cfg.n_cycles,
    }
    return GSAResult(cfg, spec, X, Y, indices, oat_spread, diverged, skipped, timings)

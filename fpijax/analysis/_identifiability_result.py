"""``fpijax.analysis._identifiability_result``: what ``fpijax identifiability`` reports.

:class:`IdentifiabilityResult` follows the result protocol (:mod:`fpijax._result`):
``table()``, ``to_dict()``, ``plot()`` and ``save(out)`` (identifiability.json and
identifiability.png).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fpijax._jsonio import json_ready
from fpijax._result import Result, draw
from fpijax.analysis import _fisher
from fpijax.config._config import Config
from fpijax.io._writers import writer


def _short(key: str) -> str:
    return key.split(".", 1)[1]


def _number(x: float) -> Any:
    """A float for JSON: ∞ as the string 'inf' (JSON has no infinity), NaN as None."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    return "inf" if x == math.inf else float(x)


@dataclass
class IdentifiabilityResult(Result):
    """Can the config's experiment learn its plant parameters?

    ``keys`` the studied plant.* keys; ``sd[key]`` the Cramér–Rao bound of the standard
    deviation of ln p (0.05 = 5 %; ∞ where the experiment cannot see the parameter);
    ``delta[key]`` the sensitivity measure δ^msqr (dimensionless: noise levels per unit ln p,
    rms over the samples); ``effect[key]`` False where the parameter has no measurable
    effect; ``partner[key]``/``partner_gamma[key]`` its worst pair and that pair's
    collinearity index γ; ``learnable[key]`` sd ≤ 0.1; ``gamma`` γ of the whole set,
    ``pairs`` {(a, b): γ}, ``triple`` (keys, γ) the most collinear triple; ``invisible`` the
    directions the experiment cannot see; ``not_studied`` {key: why}; ``status`` 'ok',
    'diverged' (the floor run diverged: nothing else is computed) or 'replay-diverged'.
    ``floor_summary`` the floor run's summaries (force_max, overflow, ...).
    ``t`` (cycles,), ``sens`` (cycles, C, K) ∂z/∂ln p over σ_z (noise levels per unit
    ln p), for the figure; ``components`` the measured components' labels, ``sigma`` their
    noise levels in their units.
    """

    config: Config
    loop: str
    measure: tuple[str, ...]
    components: tuple[str, ...]
    keys: tuple[str, ...]
    status: str
    sd: dict = field(default_factory=dict)
    delta: dict = field(default_factory=dict)
    effect: dict = field(default_factory=dict)
    partner: dict = field(default_factory=dict)
    partner_gamma: dict = field(default_factory=dict)
    learnable: dict = field(default_factory=dict)
    gamma: float = math.nan
    pairs: dict = field(default_factory=dict)
    triple: Any = None
    invisible: list = field(default_factory=list)
    not_studied: dict = field(default_factory=dict)
    sigma: dict = field(default_factory=dict)
    sample_interval: float = math.nan
    base: dict = field(default_factory=dict)
    t_diverged: float | None = None
    fim: Any = field(default=None, repr=False)
    t: Any = field(default=None, repr=False)
    sens: Any = field(default=None, repr=False)
    mask: Any = field(default=None, repr=False)
    timings: dict = field(default_factory=dict, repr=False)
    floor_summary: dict = field(default_factory=dict, repr=False)  # the floor run's summaries

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def unit(self, component: str) -> str:
        plant = self.config.plant_type
        if component.startswith("Q"):
            return plant.unit("u")
        return plant.unit(component) or plant.unit("y")

    def sd_text(self, key: str) -> str:
        sd = self.sd[key]
        return "∞" if sd == math.inf else f"{100 * sd:.3g} %"

    def verdict(self, key: str) -> str:
        """One line on ``key``: learnable, or why not."""
        if not self.effect.get(key, True):
            return (f"{_short(key)} has no measurable effect on what is measured here "
                    f"(sensitivity below {_fisher.NO_EFFECT:g} of the largest)")
        if self.learnable[key]:
            return f"learnable (sd {self.sd_text(key)})"
        partner, g = self.partner.get(key), self.partner_gamma.get(key, math.nan)
        for d in self.invisible:
            if key in d["coefficients"] and len(d["coefficients"]) > 1:
                return (f"not learnable (sd {self.sd_text(key)}): {d['text']} is invisible; "
                        f"what it learns is {d['learns']}")
        if partner and g >= _fisher.COLLINEAR:
            return (f"not learnable (sd {self.sd_text(key)}): compensated by "
                    f"{_short(partner)} (γ {g:.3g})")
        return f"not learnable (sd {self.sd_text(key)}): too little effect at this noise"

    def table(self) -> str:
        """The per-parameter table, the set's collinearity, the invisible directions."""
        cfg = self.config
        head = (f"identifiability '{cfg.name}' ({cfg.plant_type.name}), {self.loop} loop, "
                "measuring " + ", ".join(
                    f"{c} (σ {self.sigma[c]:.4g} {self.unit(c)})".replace(" )", ")")
                    for c in self.components))
        if not self.ok:
            t = cfg.plant_type.unit("t")
            what = "floor run" if self.status == "diverged" else "open-loop replay"
            return (head + f"\nthe {what} diverges at t = {self.t_diverged:g} {t}: this "
                    "experiment has no identifiability (nothing else computed)")
        width = max(9, *(len(k) for k in self.keys))
        lines = [head, f"{'parameter':<{width}}  {'value':>10}  {'sd':>9}  {'delta':>10}  "
                       f"{'worst partner (γ)':<22}  learnable"]
        for k in self.keys:
            p = self.partner.get(k)
            partner = f"{_short(p)} ({self.partner_gamma[k]:.3g})" if p else "-"
            lines.append(f"{k:<{width}}  {self.base[k]:>10.4g}  {self.sd_text(k):>9}  "
                         f"{self.delta[k]:>10.3e}  {partner:<22}  "
                         f"{'yes' if self.learnable[k] else 'no'}")
        lines.append("(sd: Cramér–Rao bound of the relative standard deviation, learnable at "
                     f"sd ≤ {100 * _fisher.LEARNABLE_SD:g} %; delta: rms sensitivity in noise "
                     "levels per unit ln p; γ ≥ 10: the pair's errors compensate each other)")
        triple = (f"; most collinear triple {', '.join(map(_short, self.triple[0]))} "
                  f"(γ {self.triple[1]:.3g})" if self.triple else "")
        lines.append(f"γ of the whole set: {self.gamma:.3g}{triple}")
        for d in self.invisible:
            if d.get("kind") == "null space":
                lines.append(f"invisible direction: {d['text']} (it acts, but below the "
                             "Fisher matrix's numerical resolution: sd ∞)")
                continue
            g = 1 / math.sqrt(d["eigenvalue"]) if d["eigenvalue"] > 0 else math.inf
            lines.append(f"invisible direction (γ {g:.3g}): {d['text']}; what it learns: "
                         f"{d['learns']}")
        for k in self.keys:
            if not self.effect[k]:
                lines.append(f"{k}: {self.verdict(k)}; sd ∞")
        if self.not_studied:
            lines.append("not studied: " + "; ".join(f"{k} ({why})"
                                                     for k, why in self.not_studied.items()))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data (∞ as 'inf'): what identifiability.json holds."""
        per = {
            k: {"value": self.base.get(k), "sd": _number(self.sd.get(k)),
                "delta": self.delta.get(k), "effect": self.effect.get(k),
                "partner": self.partner.get(k),
                "partner_gamma": _number(self.partner_gamma.get(k)),
                "learnable": self.learnable.get(k),
                "verdict": self.verdict(k) if self.ok else None}
            for k in self.keys
        }
        return json_ready({
            "table": self.table(),  # the findings as printed (fpijax report reads it back)
            "point": self.config.to_dict(),
            "status": self.status,
            "t_diverged": self.t_diverged,
            "loop": self.loop,
            "measure": list(self.measure),
            "noise": {c: self.sigma[c] for c in self.components if c in self.sigma},
            "units": {c: self.unit(c) for c in self.components},
            "sample_interval": self.sample_interval,
            "parameters": per,
            "gamma": _number(self.gamma),
            "pairs": [{"keys": list(k), "gamma": _number(g)} for k, g in self.pairs.items()],
            "triple": (None if not self.triple else
                       {"keys": list(self.triple[0]), "gamma": _number(self.triple[1])}),
            "invisible": self.invisible,
            "not_studied": self.not_studied,
            "timings": self.timings,
        })

    def plot(self, ax=None):
        """The normalised sensitivities over time per measured signal and the pair
        collinearity map (drawn by :func:`fpijax.plots.plot_identifiability`).

        **Returns:**

        The Figure.
        """
        return draw(self, ax=ax)


@writer(IdentifiabilityResult, "identifiability")
def write_identifiability(result: IdentifiabilityResult):
    """The files of an identifiability result (:meth:`IdentifiabilityResult.save` writes
    them): identifiability.png (where the floor run did not diverge), then
    identifiability.json (:meth:`IdentifiabilityResult.to_dict`)."""
    figures = (lambda: {"identifiability": result.plot()}) if result.ok else None
    return {"identifiability.json": result.to_dict()}, figures


def build_result(config, spec, ex) -> IdentifiabilityResult:
    """The result from :func:`fpijax.analysis._identifiability.experiment`'s dict."""
    labels = tuple(c[0] for c in spec.components)
    common = dict(config=config, loop=spec.loop, measure=spec.measure, components=labels,
                  keys=spec.keys, not_studied=spec.not_studied,
                  sample_interval=spec.sample_interval,
                  base={k: float(ex["floor"].get(k)) for k in spec.keys})
    if ex["status"] != "ok":
        return IdentifiabilityResult(status=ex["status"], t_diverged=ex.get("t_diverged"),
                                     **common)
    WS = _fisher.weighted(ex["S"], ex["mask"], ex["sigma"], ex["weight"])
    a = _fisher.analyse(WS, spec.keys)
    return IdentifiabilityResult(
        status="ok", sd=a["sd"], delta=a["delta"], effect=a["effect"], partner=a["partner"],
        partner_gamma=a["partner_gamma"], learnable=a["learnable"], gamma=a["gamma"],
        pairs=a["pairs"], triple=a["triple"], invisible=a["invisible"],
        sigma=dict(zip(labels, map(float, ex["sigma"]), strict=True)), fim=a["fim"],
        t=ex["t"], sens=ex["S"] / np.asarray(ex["sigma"])[None, :, None], mask=ex["mask"],
        timings=ex["timings"], floor_summary={k: v.item() for k, v in ex["summary"].items()},
        **common)

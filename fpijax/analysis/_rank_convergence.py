"""How sure a rank band is: E's Richardson limit in dt with its error bar, and borderline rows.

E converges to first order in the control cycle τ = ``simulation.dt`` (on the duffing preset
E10(k) reads 0.886, 0.951 and 0.993 at dt 4e-3, 1e-3 and 1.25e-4, toward 1). A band read
on E at one dt can therefore flip on a few per cent of discretisation. ``rank(...,
convergence=True)`` measures every step and the floor also at dt/2 and reports, per step,

    E∞ = 2·E(dt/2) − E(dt)      (Richardson's estimate of the dt → 0 limit)
    bar = |E(dt/2) − E(dt)|     (its error bar: the first-order term it removed)

then takes the worse step as E itself does (the larger E∞ of the ±10 % steps is E10∞, with
that step's bar). The band is read on E∞.

*Borderline* rows: without convergence, a row whose E10 or E50 lies within 15 % of the
threshold that decides its band (1 for E10, 0.1 for E50); with it, a row whose threshold lies
inside E∞ ± bar. E50 decides only where *can stay rough* is open (E10 below 1 or itself
borderline, a ±50 % step measured, no step broken), so only there can it make a row
borderline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NEAR = 0.15  # without convergence: borderline within this relative distance of a threshold


@dataclass
class Convergence:
    """One row's steps measured again at dt/2, and E's Richardson limit. Dicts are keyed by
    the step (−0.5 … 0.5), as in :class:`~fpijax.analysis._rank.RankRow`.

    - `dt`: the halved control cycle (in the plant's time unit).
    - `status`: each step's status at dt/2.
    - `elasticity`: E at dt/2 (NaN unless measured there).
    - `limit`: E∞ = 2·E(dt/2) − E(dt) (NaN unless measured at both dt).
    - `bar`: |E(dt/2) − E(dt)|, E∞'s error bar (NaN where ``limit`` is).
    - `E10`, `E10_bar`: the larger E∞ of the ±10 % steps, and that step's bar.
    - `E50`, `E50_bar`: the same over the ±50 % steps.
    """

    dt: float
    status: dict[float, str]
    elasticity: dict[float, float]
    limit: dict[float, float]
    bar: dict[float, float]
    E10: float
    E10_bar: float
    E50: float
    E50_bar: float

    def to_dict(self) -> dict:
        """Plain data, steps keyed by ``str(step)`` as in rank.json."""
        return {
            "dt": self.dt,
            "steps": {str(s): {"status": self.status[s], "elasticity": self.elasticity[s],
                               "limit": self.limit[s], "bar": self.bar[s]}
                      for s in self.status},
            "E10": self.E10, "E10_bar": self.E10_bar, "E50": self.E50, "E50_bar": self.E50_bar,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Convergence:
        """The inverse of :meth:`to_dict` (None read as NaN)."""
        steps = {float(s): v for s, v in data["steps"].items()}
        num = lambda v: float("nan") if v is None else float(v)  # noqa: E731
        return cls(
            dt=float(data["dt"]),
            status={s: v["status"] for s, v in steps.items()},
            elasticity={s: num(v["elasticity"]) for s, v in steps.items()},
            limit={s: num(v["limit"]) for s, v in steps.items()},
            bar={s: num(v["bar"]) for s, v in steps.items()},
            **{k: num(data[k]) for k in ("E10", "E10_bar", "E50", "E50_bar")},
        )


def richardson(dt_half: float, elasticity: dict, half_status: dict, half_elasticity: dict,
               small, large) -> Convergence:
    """E∞ and its bar per step, then the worse step of each pair, as for E.

    **Arguments:**

    - `dt_half`: the halved control cycle.
    - `elasticity`: E per step at dt (NaN unless measured).
    - `half_status`, `half_elasticity`: each step's status and E at dt/2.
    - `small`, `large`: the ±10 % and ±50 % steps.

    **Returns:**

    A :class:`Convergence`.
    """
    limit, bar = {}, {}
    for step, e in elasticity.items():
        h = half_elasticity[step]
        both = np.isfinite(e) and np.isfinite(h)
        limit[step] = 2.0 * h - e if both else float("nan")
        bar[step] = abs(h - e) if both else float("nan")
    (e10, bar10), (e50, bar50) = _worse(limit, bar, small), _worse(limit, bar, large)
    return Convergence(dt_half, dict(half_status), dict(half_elasticity), limit, bar,
                       e10, bar10, e50, bar50)


def _worse(limit: dict, bar: dict, steps) -> tuple[float, float]:
    finite = [s for s in steps if np.isfinite(limit[s])]
    if not finite:
        return float("nan"), float("nan")
    worst = max(finite, key=lambda s: limit[s])
    return limit[worst], bar[worst]


def combined_status(status: dict, half_status: dict) -> dict:
    """Per step, the status at dt unless it was measured there and not at dt/2: a step that
    breaks at either dt is not a measurement of the limit."""
    return {s: half_status[s] if st == "measured" and half_status[s] != "measured" else st
            for s, st in status.items()}


def _near(value: float, bar: float | None, threshold: float) -> bool:
    if not np.isfinite(value):
        return False
    if bar is None:
        return abs(value - threshold) <= NEAR * threshold
    return bool(np.isfinite(bar)) and value - bar <= threshold <= value + bar


def borderline_note(*, e10: float, e50: float, bars: tuple[float, float] | None,
                    broken: bool, thresholds: tuple[float, float], name: str) -> str:
    """'' where the row's band is clear; else a sentence saying which threshold is near and
    what would settle it.

    **Arguments:**

    - `e10`, `e50`: what the band is read on (E10, E50; E10∞, E50∞ with convergence; the
      ratios where the nominal demands no response).
    - `bars`: the error bars of E10∞ and E50∞ (None without convergence: the 15 % rule).
    - `broken`: a step could not start, diverged or overflowed (*can stay rough* is closed).
    - `thresholds`: (precise, rough): 1 and 0.1 on E.
    - `name`: "E" or "ratio", as the band's basis names it.

    **Returns:**

    The note, or ''.
    """
    precise, rough = thresholds
    limit = "∞" if bars is not None else ""
    bar10, bar50 = bars if bars is not None else (None, None)
    near10 = _near(e10, bar10, precise)
    rough_open = np.isfinite(e50) and not broken and (e10 < precise or near10)
    near50 = bool(rough_open) and _near(e50, bar50, rough)
    said = []
    for near, value, bar, threshold, which in ((near10, e10, bar10, precise, "10"),
                                               (near50, e50, bar50, rough, "50")):
        if not near:
            continue
        if bar is None:
            said.append(f"{name}{which} = {value:.3g} lies within {NEAR:.0%} of {threshold:g}")
        else:
            said.append(f"{threshold:g} lies inside {name}{which}{limit} = {value:.3g} ± "
                        f"{bar:.2g}")
    if not said:
        return ""
    if name == "ratio":
        settle = ("the ratio scales with 1/dt, so no dt settles it; a nominal that demands a "
                  "response lets E decide")
    elif bars is None:
        settle = ("rank --convergence (convergence=True) settles it: E's limit in dt with "
                  "its error bar")
    else:
        settle = "a smaller simulation.dt narrows the bar and settles it"
    return f"borderline: {'; '.join(said)}; {settle}"

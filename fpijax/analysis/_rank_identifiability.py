"""``fpijax rank --identifiability``: beside each band, can this experiment learn it?

For the rank's config, :func:`fpijax.identifiability` (closed loop, measuring y and Q at 1 %
noise unless the config's ``identifiability:`` section says otherwise) gives per parameter
sd, its worst partner (γ) and ``learnable``. The same compiled program also differentiates
every plant state the experiment does not measure, so a parameter that matters but cannot be
learned is told which one added signal would make it learnable (at 1 % of that signal's
largest magnitude), if one does.

The sentence per row:

- identify precisely and learnable: "identify it; this experiment can (sd 3 %)";
- identify precisely and not learnable: "it matters, but this experiment cannot tell it from
  VI: what it learns is p3/VI; measure I, or design another experiment (fpijax design)";
- moderate: "moderate; this experiment learns it to sd 5 %" (or cannot);
- can stay rough: "can stay rough".

Vocabulary: *learnable* (here) is about the measured signals at their noise (Cramér–Rao);
``fpijax identify``'s *identifiable* is about fitting the model to this closed loop through
the significance metric: whether the metric's curvature detects a 10 % error. A parameter can
be learnable from the signals and still not be found by the metric's fit, and the other way.
"""

from __future__ import annotations

import math

from fpijax.analysis import _fisher

LEARNABLE_NOTE = (
    "learnable: the measured signals at their noise determine it to sd <= 10 % (Cramér–Rao "
    "bound, fpijax identifiability); fpijax identify's 'identifiable' asks another question: "
    "whether fitting the model through the significance metric finds its value"
)


def _short(key: str) -> str:
    return key.split(".", 1)[1]


def measured_and_extra(config):
    """(the identifiability spec of the rank's config, the same with every unmeasured plant
    state added to ``measure``): one program gives both."""
    import dataclasses

    from fpijax.analysis._identifiability import parse_spec

    spec = parse_spec(config)
    labels = {c[0] for c in spec.components}
    extra = [s for s in config.model_type.states if s not in labels]
    full = parse_spec(config, measure=[*spec.measure, *extra])
    return spec, dataclasses.replace(full, optional=tuple(extra)), extra


def suggestions(ex_full, spec, full_spec, extra, keys) -> dict:
    """{key: the first unmeasured state that makes it learnable when added} (or None)."""
    import numpy as np

    n_measured = len(spec.components)
    out = {}
    for key in keys:
        j = full_spec.keys.index(key)
        out[key] = None
        for i, state in enumerate(extra):
            cols = list(range(n_measured)) + [n_measured + i]
            WS = _fisher.weighted(ex_full["S"][:, cols], ex_full["mask"],
                                  np.asarray(ex_full["sigma"])[cols], ex_full["weight"])
            if _fisher.analyse(WS, full_spec.keys)["sd"][full_spec.keys[j]] <= \
                    _fisher.LEARNABLE_SD:
                out[key] = state
                break
    return out


def sentence(band: str, key: str, ident, suggestion: str | None) -> str:
    """The combined answer for one row (module docstring)."""
    if key not in ident.sd:
        return band
    sd = ident.sd_text(key)
    if band == "identify precisely":
        if ident.learnable[key]:
            return f"identify it; this experiment can (sd {sd})"
        partner = ident.partner.get(key)
        learns = next((d["learns"] for d in ident.invisible
                       if key in d["coefficients"] and len(d["coefficients"]) == 2), None)
        wider = next((d["text"] for d in ident.invisible
                      if key in d["coefficients"] and len(d["coefficients"]) > 2), None)
        if not ident.effect[key]:
            why = "this experiment does not see it (no measurable effect)"
        elif partner and (learns or ident.partner_gamma[key] >= _fisher.COLLINEAR):
            why = f"this experiment cannot tell it from {_short(partner)}"
            g = ident.partner_gamma[key]
            why += f": what it learns is {learns}" if learns else f" (γ {g:.3g})"
        elif wider:
            why = f"this experiment cannot see the direction {wider}"
        else:
            why = f"this experiment sees too little of it (sd {sd})"
        fix = f"measure {suggestion}, or design" if suggestion else "design"
        return f"it matters, but {why}; {fix} another experiment (fpijax design)"
    if band == "moderate":
        return (f"moderate; this experiment learns it (sd {sd})" if ident.learnable[key]
                else f"moderate; this experiment cannot learn it (sd {sd})")
    return band


def identifiability_columns(config, rows) -> tuple[dict, object]:
    """The extra columns of ``rank --identifiability`` for the rank's rows.

    **Arguments:**

    - `config`: the rank's config.
    - `rows`: its :class:`~fpijax.analysis._rank.RankRow` list.

    **Returns:**

    ({row key: {sd, partner, partner_gamma, learnable, suggestion, sentence}}, the
    :class:`~fpijax.IdentifiabilityResult` of the measured signals).
    """
    import time

    from fpijax.analysis._identifiability import experiment
    from fpijax.analysis._identifiability_result import build_result

    start = time.perf_counter()
    spec, full, extra = measured_and_extra(config)
    ex = experiment(config, full)
    ident = build_result(config, spec, _measured_part(ex, len(spec.components)))
    hard = [k for k in spec.keys if ident.ok and not ident.learnable[k]]
    suggested = suggestions(ex, spec, full, extra, hard) if ident.ok else {}
    ident.timings = {**ident.timings, "wall_seconds": time.perf_counter() - start}
    out = {}
    for row in rows:
        key = row.key
        if not key.startswith("plant.") or key not in ident.sd:
            why = ident.not_studied.get(key, "a model-form row" if getattr(row, "form", False)
                                        else "not studied")
            out[key] = {"sd": None, "partner": None, "partner_gamma": None,
                        "learnable": None, "suggestion": None,
                        "sentence": f"{row.band} (sd: {why})"}
            continue
        out[key] = {
            "sd": ident.sd[key], "partner": ident.partner.get(key),
            "partner_gamma": ident.partner_gamma.get(key), "learnable": ident.learnable[key],
            "suggestion": suggested.get(key),
            "sentence": sentence(row.band, key, ident, suggested.get(key)),
        }
    return out, ident


def _measured_part(ex: dict, n: int) -> dict:
    """The experiment restricted to its first ``n`` measured components."""
    if ex["status"] != "ok":
        return ex
    return {**ex, "S": ex["S"][:, :n], "Z": ex["Z"][:, :n], "sigma": ex["sigma"][:n]}


def identifiability_lines(columns: dict, ident) -> list[str]:
    """The table block that ``rank --identifiability`` prints under the rank's table."""
    if not ident.ok:
        return [ident.table()]
    head = (f"can I learn it? ({ident.loop} loop, measuring "
            + ", ".join(f"{c} at σ {ident.sigma[c]:.3g} {ident.unit(c)}".rstrip()
                       for c in ident.components) + ")")
    width = max(len(_short(k)) for k in columns)
    lines = [head, f"{'parameter':<{max(9, width)}}  {'sd':>9}  {'worst partner (γ)':<20}  "
             "learnable  answer"]
    for key, c in columns.items():
        if c["sd"] is None:
            sd = partner = learn = "-"
        else:
            sd = "∞" if c["sd"] == math.inf else f"{100 * c['sd']:.3g} %"
            partner = (f"{_short(c['partner'])} ({c['partner_gamma']:.3g})"
                       if c["partner"] else "-")
            learn = "yes" if c["learnable"] else "no"
        lines.append(f"{_short(key):<{max(9, width)}}  {sd:>9}  {partner:<20}  {learn:<9}  "
                     f"{c['sentence']}")
    lines.append(LEARNABLE_NOTE)
    return lines


def markdown_rows(result) -> list[str]:
    """The README's combined table: band and E10 from the rank, sd, worst partner (γ),
    learnable and the sentence from the identifiability columns."""
    cols = result.info["identifiability"]["columns"]
    out = ["| parameter | E10 | band | sd | worst partner (γ) | learnable | answer |",
           "|---|---|---|---|---|---|---|"]
    for row in result.rows:
        c = cols[row.key]
        sd = "—" if c["sd"] is None else ("∞" if c["sd"] == math.inf else
                                          f"{100 * c['sd']:.3g} %")
        partner = (f"{_short(c['partner'])} ({c['partner_gamma']:.3g})" if c["partner"]
                   else "—")
        learn = "—" if c["learnable"] is None else ("yes" if c["learnable"] else "no")
        e10 = f"{row.E10:.3g}" if math.isfinite(row.E10) else "—"
        out.append(f"| {_short(row.key)} | {e10} | {row.band} | {sd} | {partner} | {learn} "
                   f"| {c['sentence']} |")
    return out


def attach(result) -> None:
    """Add the identifiability columns to a :class:`~fpijax.RankResult` (in ``info``,
    which ``table()``, ``to_dict()`` and ``markdown()`` read)."""
    columns, ident = identifiability_columns(result.config, result.rows)
    result.info["identifiability"] = {
        "columns": columns, "loop": ident.loop, "measure": list(ident.measure),
        "noise": ident.sigma, "status": ident.status, "note": LEARNABLE_NOTE,
        "wall_seconds": ident.timings.get("wall_seconds"),
        "compile_seconds": ident.timings.get("compile_seconds"),
        "run_seconds": ident.timings.get("run_seconds"),
    }
    result.info["_identifiability_result"] = ident

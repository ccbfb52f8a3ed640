"""Units and long names of the outputs (no JAX, no matplotlib).

A core module: the result containers of :mod:`fpijax.batch`, the writers of :mod:`fpijax.io`
and the figures of :mod:`fpijax.plots` all label with these.

Angles (σ_d, σ_q, φ) are in rad, the tracking error in the plant's output unit
(``plant.unit("y")``), the control input in its input unit (``"u"``), times in its time unit
(``"t"``); the ratios, counts and flags are dimensionless: '' here, ``"1"`` in CF attributes
(:func:`cf_unit`). ``summary.json``, the sweep manifest, the CSV header
(``sigma_d_max [rad]``), the printed tables and the xarray Datasets take them from here.
"""

from __future__ import annotations

LONG_NAMES = {
    "sigma_d_max": "maximum of the derivative-based significance metric sigma_d",
    "sigma_d_rms": "RMS of the derivative-based significance metric sigma_d",
    "sigma_q_max": "maximum of the force-based significance metric sigma_q",
    "sigma_q_rms": "RMS of the force-based significance metric sigma_q",
    "error_max": "maximum absolute tracking error e0",
    "error_rms": "RMS of the tracking error e0",
    "force_max": "maximum absolute control input (force) u",
    "phi_max": "maximum absolute adaptive rotation angle phi",
    "mismatch_max": "maximum mispredicted response |r_real - r_def| (Euclidean for m > 1)",
    "mismatch_rel": "mismatch_max over the largest |y_N^(r)| the nominal demands (dt-free)",
    "overflow": "number of cycles whose rotation input was clipped (saturated, not measured)",
    "overflow_q": "number of cycles whose force Q or Q_hat(r_real) reached D_q and was clipped "
    "(sigma_q is then a bound; 0 where both clip)",
    "diverged": "whether the run diverged (its summaries cover the cycles before)",
    "t_diverged": "time of the divergence (NaN or null if it did not diverge)",
    "sigma_d_ratio": "sigma_d_max over that of the exact-model floor run (1: a perfect model)",
    "sigma_q_ratio": "sigma_q_max over that of the exact-model floor run (1: a perfect model)",
    "floor_diverged": "whether the exact-model floor run diverged (the ratios are then NaN)",
    "start_failed": "whether the exact plant could not start (initial state or first force "
    "not finite)",
    "cycles": "number of control cycles",
    "wall_seconds": "wall-clock time of the compiled call, compilation included",
}

_TRACE_LONG_NAMES = {
    "t": "time at the start of the control cycle",
    "error": "tracking error e0 = nominal output - output",
    "force": "control input (force) u",
    "r_des": "desired response",
    "r_def": "deformed (adaptively rotated) response input",
    "r_real": "realized response of the plant",
    "sigma_d": "derivative-based significance metric sigma_d",
    "sigma_q": "force-based significance metric sigma_q",
    "phi": "adaptive rotation angle phi",
    "r_clipped": "1 where an input of the rotation reached D and was clipped this cycle",
    "q_clipped": "1 where Q or Q_hat(r_real) reached D_q and was clipped in sigma_q this cycle",
}


def summary_unit(name: str, plant) -> str:
    """Unit of a summary of a run of ``plant`` (a :class:`fpijax.Plant`): the angles σ_d,
    σ_q and φ in rad, the tracking error in the output's unit, the force in the input's,
    t_diverged in the time unit; '' for dimensionless ones (ratios, counts, flags)."""
    flags = ("overflow", "overflow_q", "diverged", "floor_diverged", "start_failed", "cycles")
    if name.endswith(("_ratio", "_rel")) or name in flags:
        return ""
    if name == "mismatch_max":
        return response_unit(plant)
    if name.startswith(("sigma_", "phi_")):
        return "rad"
    if name.startswith("error_"):
        return plant.unit("y")
    if name.startswith("force_"):
        return plant.unit("u")
    if name == "t_diverged":
        return plant.unit("t")
    if name == "wall_seconds":
        return "s"
    return ""


def long_name(name: str) -> str:
    """A summary's long name (the name itself for one fpijax does not know)."""
    return LONG_NAMES.get(name, name)


def per_time(unit: str, time_unit: str, power: int = 1) -> str:
    """The unit of a ``power``-th time derivative of a quantity in ``unit``.

    **Arguments:**

    - `unit`: the quantity's unit ('' where dimensionless: then '1/...').
    - `time_unit`: the time unit ('' leaves ``unit`` as it is).
    - `power`: the order of the derivative.

    **Returns:**

    The unit as text: ``per_time('m', 's', 4)`` is ``'m/s^4'``.
    """
    if not time_unit:
        return unit
    denominator = time_unit if power == 1 else f"{time_unit}^{power}"
    return f"{unit or '1'}/{denominator}"


def response_unit(plant) -> str:
    """Unit of the response y^(r) (and of r_des, r_def, r_real, mismatch_max): 'm/s^4'."""
    return per_time(plant.unit("y"), plant.unit("t"), plant.order)


def trace_unit(name: str, plant) -> str:
    """Unit of a trace of a run of ``plant`` ('' where dimensionless or undeclared)."""
    y, t = plant.unit("y"), plant.unit("t")
    if name == "t":
        return t
    if name in plant.states:
        return plant.unit(name)
    if name.endswith("_free") and name[: -len("_free")] in plant.states:
        return plant.unit(name[: -len("_free")])
    if name.endswith("_nominal_rate"):
        return per_time(y, t)
    if name.endswith("_nominal"):
        return y
    if name == "error":
        return y
    if name == "force":
        return plant.unit("u")
    if name in ("r_des", "r_def", "r_real"):
        return response_unit(plant)
    if name in ("sigma_d", "sigma_q", "phi"):
        return "rad"
    return plant.unit(name)


def trace_long_name(name: str, plant) -> str:
    if name in _TRACE_LONG_NAMES:
        return _TRACE_LONG_NAMES[name]
    if name in plant.states:
        return f"state {name}"
    if name.endswith("_free"):
        return f"free motion (u = 0) of state {name[: -len('_free')]}"
    if name.endswith("_nominal_rate"):
        return f"rate of the nominal trajectory of output {name[: -len('_nominal_rate')]}"
    if name.endswith("_nominal"):
        return f"nominal trajectory of output {name[: -len('_nominal')]}"
    return name.replace("_", " ")


def cf_unit(unit: str) -> str:
    """A unit as CF conventions write it: '1' for a dimensionless quantity."""
    return unit or "1"


def with_unit(name: str, unit: str) -> str:
    """``'sigma_d_max [rad]'``, or the bare name for a dimensionless quantity."""
    return f"{name} [{unit}]" if unit else name


def summary_units(names, plant) -> dict[str, str]:
    """name → CF unit for each summary name."""
    return {n: cf_unit(summary_unit(n, plant)) for n in names}


def key_unit(config, key: str) -> str:
    """Unit of a dotted config key (a sweep axis), '' if it has none."""
    try:
        return config.unit(key) or ""
    except Exception:
        return ""


def key_long_name(config, key: str) -> str:
    keys = getattr(config, "keys", None)
    spec = keys.get(key) if hasattr(keys, "get") and not callable(keys) else None
    doc = getattr(spec, "doc", "") if spec is not None else ""
    return f"{key}: {doc}" if doc else key

"""Output names of docs/method.md, in the order every output uses (no JAX import)."""

# Summaries of one run (a sweep stores one array of each per grid point).
SUMMARY_NAMES = (
    "sigma_d_max",
    "sigma_d_rms",
    "sigma_q_max",
    "sigma_q_rms",
    "error_max",
    "error_rms",
    "force_max",
    "phi_max",
    "mismatch_max",
    "mismatch_rel",
    "overflow",
    "overflow_q",
    "diverged",
    "t_diverged",
)

# The significance ratios of docs/method.md: each point's sigma_*_max over that of its exact-model
# floor run (the same configuration with every plant parameter at the model's value).
RATIO_NAMES = ("sigma_d_ratio", "sigma_q_ratio")

# What every run summary and sweep point reports: the engine's summaries, the ratios,
# whether the point's floor run diverged (then the ratios are NaN), and whether its exact
# plant could not start (initial state or first force not finite: fpijax/_doctor.py).
RESULT_NAMES = (*SUMMARY_NAMES, *RATIO_NAMES, "floor_diverged", "start_failed")

# The real-valued summaries (without the overflow count and the divergence flag and time).
COUNTS_AND_FLAGS = ("overflow", "overflow_q", "diverged", "t_diverged")
REAL_SUMMARIES = tuple(n for n in SUMMARY_NAMES if n not in COUNTS_AND_FLAGS)

# Traces of one run, one value per control cycle (shape (cycles,), or (cycles, m) for the
# m-vector signals of a plant with m > 1): time, each state by name, the nominal output and
# its rate per output component, the cycle's signals, the plant's own extra traces, and the
# free motion (u ≡ 0) of each state.
SIGNAL_TRACES = ("error", "force", "r_des", "r_def", "r_real", "sigma_d", "sigma_q", "phi")
# Per cycle, 1 where the rotation's inputs (r) or σ_q's forces (Q, Q̂(r_real)) were clipped.
CLIP_TRACES = ("r_clipped", "q_clipped")


def trace_names(plant) -> tuple[str, ...]:
    """Every trace name of a run of a plant, in output order.

    **Arguments:**

    - `plant`: the :class:`fpijax.Plant`.

    **Returns:**

    ``t``, the states, the outputs that are no state, the nominal and its rate per output,
    the cycle's signals, the clip flags, the plant's own traces and the free motion of each
    state (docs/method.md, "What each output means").
    """
    nominal = [f"{o}_nominal" for o in plant.outputs] + [f"{o}_nominal_rate" for o in plant.outputs]
    return (
        "t",
        *plant.states,
        *plant.output_traces,
        *nominal,
        *SIGNAL_TRACES,
        *CLIP_TRACES,
        *plant.traces,
        *(f"{s}_free" for s in plant.states),
    )

"""Output names of SPEC §4, in the order every output uses (no JAX import)."""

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
    "overflow",
    "diverged",
    "t_diverged",
)

# The real-valued summaries (without the overflow count and the divergence flag and time).
REAL_SUMMARIES = tuple(n for n in SUMMARY_NAMES if n not in ("overflow", "diverged", "t_diverged"))

# Traces of one run, one value per control cycle.
TRACE_NAMES = (
    "t",
    "q1",
    "q2",
    "v1",
    "v2",
    "q2_nominal",
    "v2_nominal",  # beyond SPEC: q2N', for the phase plot
    "error",
    "force",
    "r_des",
    "r_def",
    "r_real",
    "sigma_d",
    "sigma_q",
    "phi",
    "spring1_elongation",
    "q1_free",
    "q2_free",
)

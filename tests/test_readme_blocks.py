"""The README's user-law, user-nominal, sliding and model-form blocks run, print the numbers
their comments give, and show what the text says: K = 1 is the rotation bit for bit, a kink
is refused naming its order and time, and the sliding and form runs reproduce SPEC §9.3's
check values (an independent implementation)."""

import numpy as np
import pytest
from readme_blocks import printed_numbers, promised, run_block

# SPEC §9.3 check values (independent implementation).
SLIDING_DUFFING = {"sigma_d_max": 5.000906e-02, "error_max": 1.905826e-05}
ARM2_FORM = {"sigma_d_max": 2.854730e-02, "error_max": 1.123136e-04, "mismatch_rel": 1.541458}
ARM2_FORM_FLOOR = {"sigma_d_max": 1.429986e-04, "mismatch_rel": 7.722130e-03}
SPEC_RTOL = 2e-6  # the table's 7 significant digits


def test_the_user_law_block_prints_its_numbers_and_k_1_is_the_rotation_bitwise():
    printed, got = run_block("law", """
import numpy as np
short = {"plant": {"m2": 1.5}, "simulation": {"t_end": 2.0}}
plain = fpijax.run(short)
k1 = fpijax.run({**short, "controller": {"law": RAMPED, "ramp_K": 1.0}})
def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
report(
    bitwise=all(same(k1.summary[k], plain.summary[k]) for k in plain.summary
                if k != "wall_seconds"),  # a timing, not a result
    traces=all(np.array_equal(k1.traces[k], plain.traces[k]) for k in ("r_def", "sigma_d")),
    rotation=float(plain.summary["sigma_d_max"]),
    swept=[float(v) for v in ramped.summary["sigma_d_max"]],
)
""")
    assert printed_numbers(printed) == promised("law")
    assert got["bitwise"] and got["traces"]
    np.testing.assert_allclose(got["swept"][0], got["rotation"], rtol=1e-12)  # sweep K = 1


def test_the_user_nominal_block_prints_its_numbers_and_a_kink_is_refused():
    printed, got = run_block("nominal", """
KINK = 120.0  # min: the ramp 160 -> 110 mg/dL ends here, slope -50/120 mg/dL/min before
kinked = fpijax.Nominal.from_function(
    "readme_glucose_ramp", lambda t, p: jnp.where(t < KINK, 160.0 - 50.0 * t / KINK, 110.0))
try:
    fpijax.run({**config, "nominal": {"kind": kinked}})
    report(refused=None)
except fpijax.NominalError as exc:
    report(refused=str(exc))
""")
    assert printed_numbers(printed) == promised("nominal")
    message = got["refused"]
    assert message is not None, "the kinked target was not refused"
    # The README quotes this; the times must bracket the kink and the slope be -50/120.
    assert "its derivative of order 1 jumps between t = 119.9988 and 120.0006 min" in message
    assert f"{-50.0 / 120.0:.6g} mg/dL/min before" in message


def test_the_sliding_block_reproduces_spec_9_3():
    printed, got = run_block("sliding", "report(**{k: float(run.summary[k]) for k in "
                                        "('sigma_d_max', 'error_max')})")
    assert printed_numbers(printed) == promised("sliding")
    for key, want in SLIDING_DUFFING.items():
        np.testing.assert_allclose(got[key], want, rtol=SPEC_RTOL, err_msg=key)


@pytest.mark.slow
def test_the_model_form_block_reproduces_spec_9_3_and_its_floor():
    printed, got = run_block("form", "report(**{k: float(s[k]) for k in "
                                     "('sigma_d_max', 'error_max', 'mismatch_rel', "
                                     "'sigma_d_ratio')})")
    assert printed_numbers(printed) == promised("form")
    for key, want in ARM2_FORM.items():
        np.testing.assert_allclose(got[key], want, rtol=SPEC_RTOL, err_msg=key)
    # The ratio is over the model controlling itself (SPEC §9.2), not over the exact arm2.
    ratio = ARM2_FORM["sigma_d_max"] / ARM2_FORM_FLOOR["sigma_d_max"]
    np.testing.assert_allclose(got["sigma_d_ratio"], ratio, rtol=5e-6)


@pytest.mark.slow
def test_the_rank_form_block_gives_the_form_row_its_excess_over_its_floor():
    printed, got = run_block("rank-form", """
row = next(x for x in r.rows if x.key == "model.type=arm2_no_coriolis")
report(E10=row.E10, E50=row.E50, band=row.band, form=row.form)
""")
    # E of a form = mismatch_rel(form) − mismatch_rel(the form controlling itself), SPEC §9.3.
    excess = ARM2_FORM["mismatch_rel"] - ARM2_FORM_FLOOR["mismatch_rel"]
    assert got["form"] and got["band"] == "identify precisely"
    np.testing.assert_allclose([got["E10"], got["E50"]], excess, rtol=1e-5)
    assert f"{excess:.3g}" == "1.53" and "model.type=arm2_no_coriolis" in printed


def test_the_simulate_block_prints_its_numbers_equal_to_run():
    printed, got = run_block("simulate", """
run = fpijax.run({"plant": {"m2": 1.5}, "simulation": {"t_end": 2.0}})
report(same=all(abs(float(sim.summary[k]) / run.summary[k] - 1) < 1e-12  # run: a few ulp
                for k in ("sigma_d_max", "error_max")),
       dtype=str(sim.summary["sigma_d_max"].dtype))
""")
    assert printed_numbers(printed) == promised("simulate")
    assert got["same"] and got["dtype"] == "float64"

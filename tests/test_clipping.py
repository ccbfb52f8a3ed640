"""Cycles where σ_q's forces clip at D_q are counted (``overflow_q``) and traced
(``q_clipped``); an output that is no state is traced under its own name."""

import jax.numpy as jnp
import numpy as np
import pytest

import fpijax

# Soft compression spring and a heavy second mass on the bilinear base: the force grows past
# D_q = 1000 N in the last cycles before the run diverges.
CLIPPING = {"plant.m2": 2.0, "plant.kc": 2000.0}


def test_clipped_force_cycles_are_counted_and_traced():
    result = fpijax.run("sweeps/m2_kc.yaml", **CLIPPING)
    s, tr = result.summary, result.traces
    clipped = tr["q_clipped"] == 1.0
    assert s["overflow_q"] == int(clipped.sum()) > 0
    D_q = result.config.controller.D_q
    big = np.abs(tr["force"]) >= D_q
    assert np.all(clipped[big])  # the applied force alone is enough to count
    # Where both forces clip, both augment to the same vector: σ_q is exactly 0 there.
    zero = tr["sigma_q"] == 0.0
    assert zero.sum() > 0 and np.all(clipped[zero])


# The clipped run's test stays fast: its count equals its clipped cycles exactly.
@pytest.mark.slow
def test_an_unclipped_run_counts_nothing():
    result = fpijax.run(None, **{"plant.m2": 1.3, "simulation.t_end": 1.0})
    assert result.summary["overflow_q"] == 0 and np.nansum(result.traces["q_clipped"]) == 0


def test_an_output_that_is_no_state_is_traced():
    """A first-order plant whose output is 2·x (named "index", like an anaesthesia monitor's
    BIS): the trace ``index`` is h along the run."""
    plant = fpijax.Plant(
        name="scaled_lag",
        states=("x",),
        outputs=("index",),
        order=1,
        params={"a": fpijax.Param(1.0, "1/s", 0.0, 10.0, "rate", positive=True)},
        vector_field=lambda s, u, p: (-p.a * s[0] + u,),
        output=lambda s, p: 2.0 * s[0],
        initial_state=lambda nominal, p: (nominal[0] / 2.0,),
        units={"x": "1", "index": "1", "y": "1", "u": "1/s", "t": "s"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 0.5, "omega": 1.0, "offset": 1.0},
            "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 100.0},
            "simulation": {"t_end": 1.0},
        },
    )
    result = fpijax.run({"plant": {"type": plant, "a": 1.2}})
    tr = result.traces
    np.testing.assert_allclose(tr["index"], 2.0 * tr["x"], rtol=1e-15)
    np.testing.assert_allclose(tr["index"], tr["index_nominal"] - tr["error"], rtol=1e-12)
    assert float(jnp.max(jnp.abs(tr["error"]))) < 1e-2

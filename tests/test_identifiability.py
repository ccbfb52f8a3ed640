"""fpijax identifiability against independent references: central finite differences of the
measured signals, the check values of an independent implementation, closed forms of the
Fisher matrix's reading, and structural identifiability by symident (Lie symmetries of the
rational ODE, written here from the equations in docs/method.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError
from fpijax.analysis import _fisher
from fpijax.analysis._identifiability import experiment, parse_spec, signals
from fpijax.analysis._sensitivity import floor_config
from fpijax.config._load import load_config

# ---------------------------------------------------------------------------------------
# The reading of W·S (pure NumPy: closed forms)
# ---------------------------------------------------------------------------------------


def test_fisher_reading_closed_forms():
    """Two orthogonal columns: sd = 1/norm, γ = 1; a third column = a + b: the direction
    ln a + ln b − ln c is invisible (sd ∞), and a column 1e-12 of the largest has no
    measurable effect (sd ∞, δ reported, never NaN)."""
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(400, 3)))
    a, b, tiny = 30.0 * q[:, 0], 5.0 * q[:, 1], 1e-12 * q[:, 2]
    out = _fisher.analyse(np.stack([a, b], axis=1), ["plant.a", "plant.b"])
    assert out["sd"]["plant.a"] == pytest.approx(1 / 30.0, rel=1e-12)
    assert out["sd"]["plant.b"] == pytest.approx(1 / 5.0, rel=1e-12)
    assert out["learnable"] == {"plant.a": True, "plant.b": False}
    assert out["gamma"] == pytest.approx(1.0, rel=1e-12)
    assert out["delta"]["plant.a"] == pytest.approx(30.0 / math.sqrt(400), rel=1e-12)

    out = _fisher.analyse(np.stack([a, b, a + b, tiny], axis=1),
                          ["plant.a", "plant.b", "plant.c", "plant.d"])
    assert all(out["sd"][k] == math.inf for k in ("plant.a", "plant.b", "plant.c"))
    assert out["gamma"] == math.inf
    (d,) = out["invisible"]
    u = np.array([d["coefficients"].get(k, 0.0) for k in ("plant.a", "plant.b", "plant.c")])
    expected = np.array([1.0, 1.0, -1.0]) / math.sqrt(3)
    assert abs(abs(u @ expected) - 1.0) < 1e-9
    assert out["effect"]["plant.d"] is False and out["sd"]["plant.d"] == math.inf
    assert out["delta"]["plant.d"] == pytest.approx(1e-12 / math.sqrt(400), rel=1e-9)
    assert not any(isinstance(v, float) and math.isnan(v) for v in out["sd"].values())


def test_learnable_combination_text():
    """ln a + ln b invisible → the ratio a/b is learned; ln a − ln b → the product a·b."""
    assert _fisher.learnable_text({"plant.a": 0.7, "plant.b": 0.7}) == "a/b"
    assert _fisher.learnable_text({"plant.a": 0.7, "plant.b": -0.7}) == "a·b"
    assert _fisher.direction_text({"plant.a": 0.7, "plant.b": -0.7}) == "ln a − ln b"


# ---------------------------------------------------------------------------------------
# The FIM against central finite differences of the signals
# ---------------------------------------------------------------------------------------


def _fd_fim(config, spec, h=1e-4):
    """The FIM from central differences of the measured signals, step h in ln p, with the
    analysis's own noise levels, samples and counted cycles."""
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config

    ex = experiment(config, spec)
    floor = floor_config(config)
    params, static = from_config(floor)
    base = np.array([float(floor.get(k)) for k in spec.keys])
    if spec.loop == "open":
        from fpijax.analysis._identifiability import floor_run

        replay = jnp.asarray(floor_run(floor)[1]["force"])
    else:
        replay = jnp.zeros((floor.n_cycles,))
    K = len(spec.keys)
    steps = np.concatenate([np.eye(K), -np.eye(K)]) * h
    values = base[None, :] * np.exp(steps)

    def one(v):
        return signals(v, params, static, spec.keys, spec.components, spec.loop, replay)[0]

    Z = np.asarray(jax.jit(jax.vmap(one))(jnp.asarray(values)))
    S = np.moveaxis((Z[:K] - Z[K:]) / (2 * h), 0, -1)
    WS = _fisher.weighted(S, ex["mask"], ex["sigma"], ex["weight"])
    WS_ad = _fisher.weighted(ex["S"], ex["mask"], ex["sigma"], ex["weight"])
    return WS_ad.T @ WS_ad, WS.T @ WS


def _assert_fim_close(F_ad, F_fd):
    atol = 1e-12 * np.abs(F_fd).max()
    np.testing.assert_allclose(F_ad, F_fd, rtol=1e-4, atol=atol)


@pytest.mark.parametrize("loop", ["closed", "open"])
def test_fim_matches_central_differences_duffing(loop):
    config = load_config("sweeps/duffing.yaml", {"simulation.t_end": 3.0})
    spec = parse_spec(config, loop=loop)
    _assert_fim_close(*_fd_fim(config, spec))


@pytest.mark.slow
@pytest.mark.parametrize("loop", ["closed", "open"])
def test_fim_matches_central_differences_bergman(loop):
    """bergman with a meal (so w and meal_tau act), measuring G and the state I too."""
    config = load_config("sweeps/bergman.yaml", {"simulation.t_end": 180.0, "initial.M": 3.0})
    measure = ["y", "I", "Q"] if loop == "closed" else ["y", "I"]
    spec = parse_spec(config, loop=loop, measure=measure)
    _assert_fim_close(*_fd_fim(config, spec))


# ---------------------------------------------------------------------------------------
# Check values of an independent implementation; the barely acting kc
# ---------------------------------------------------------------------------------------


@pytest.mark.slow
def test_check_values_two_mass():
    """two_mass defaults, t_end 2, closed loop, measuring y and Q, noise 1 % of each
    component's largest magnitude, Δ = t_end/1000: sd of m1, m2, k1, k2 and γ."""
    result = fpijax.identifiability(
        None, keys=["plant.m1", "plant.m2", "plant.k1", "plant.k2"], simulation__t_end=2.0
    )
    expected = {"plant.m1": 0.0593, "plant.m2": 0.0829, "plant.k1": 0.00403,
                "plant.k2": 0.000323}
    for key, sd in expected.items():
        assert result.sd[key] == pytest.approx(sd, rel=6e-3), key
    assert result.gamma == pytest.approx(1.87, rel=6e-3)
    worst = max(result.pairs, key=result.pairs.get)
    assert worst == ("plant.m1", "plant.m2")
    assert result.pairs[worst] == pytest.approx(1.8, rel=0.03)
    assert all(g < 10 for g in result.pairs.values())


@pytest.mark.slow
def test_barely_acting_and_no_effect(tmp_path):
    """two_mass biased: spring 1 never compresses, so kc barely acts (δ about 1e-6 of
    k1's) and is reported with its δ and sd; k6 and eps (active only in compression) fall
    under the no-effect tolerance, with a message, sd ∞ and never NaN."""
    result = fpijax.identifiability(
        None, keys=["plant.k1", "plant.kc", "plant.k6", "plant.eps"], simulation__t_end=2.0
    )
    ratio = result.delta["plant.kc"] / result.delta["plant.k1"]
    assert 1e-7 < ratio < 1e-5
    assert result.effect["plant.kc"] and result.sd["plant.kc"] > 0.1
    for key in ("plant.k6", "plant.eps"):
        assert result.effect[key] is False
        assert result.sd[key] == math.inf
        assert "no measurable effect" in result.verdict(key)
    data = json.loads(result.save(tmp_path / "out").joinpath("identifiability.json")
                      .read_text())
    for key, row in data["parameters"].items():
        assert row["sd"] is not None and row["delta"] is not None, key


# ---------------------------------------------------------------------------------------
# Refusals, before anything is computed
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "given, key",
    [
        ({"loop": "open", "measure": ["y", "Q"]}, "identifiability.measure"),
        ({"measure": ["nonsense"]}, "identifiability.measure"),
        ({"loop": "sideways"}, "identifiability.loop"),
        ({"keys": ["plant.b1"]}, "identifiability.keys"),
        ({"noise": {"z": 1.0}}, "identifiability.noise"),
        ({"noise": 0.1}, "identifiability.noise"),
        ({"sample_interval": -1.0}, "identifiability.sample_interval"),
    ],
)
def test_refusals_name_the_key(given, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        parse_spec(load_config(None), **given)


def test_config_section_and_cli_refusal(tmp_path):
    """The identifiability: section is read; a bad value is exit 2 from the CLI."""
    config = load_config(None, {"identifiability.loop": "open"})
    assert parse_spec(config).loop == "open" and parse_spec(config).measure == ("y",)
    from fpijax.cli import main

    assert main(["identifiability", "sweeps/exact.yaml", "--loop", "open", "--measure", "Q",
                 "--out", str(tmp_path / "x")]) == 2


# ---------------------------------------------------------------------------------------
# Structural identifiability (symident) against the open-loop replay
# ---------------------------------------------------------------------------------------


def _gain_product_plant():
    """A rational user plant whose input gain is a product: y'' = a·b·u − c·y' − k·y. Only
    a·b acts, so ln a − ln b is invisible to any experiment."""
    from fpijax import Param, Plant

    return Plant(
        name="gain_product",
        doc="x'' = a b u - c x' - k x",
        states=("x", "v"),
        outputs=("x",),
        order=2,
        params={
            "a": Param(2.0, "1/kg", 0.0, 1e6, "gain factor a", positive=True),
            "b": Param(0.5, "1", 0.0, 1e6, "gain factor b", positive=True),
            "c": Param(0.5, "1/s", 0.0, 1e6, "damping rate"),
            "k": Param(2.0, "1/s^2", 0.0, 1e6, "stiffness rate"),
        },
        vector_field=lambda s, u, p: (s[1], p.a * p.b * u - p.c * s[1] - p.k * s[0]),
        output=lambda s, p: s[0],
        units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 1.0, "omega": 1.3, "phase": 0.0,
                        "offset": 0.0},
            "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 1000.0},
            "simulation": {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0},
        },
    )


# The equations of docs/method.md as rational ODEs for symident, with fpijax's own
# initial-state rule (x = y_N(0), v = y_N'(0) for the sine; bergman: G = y_N(0), X = 0,
# I = Ib, M = 0): a tool that assumed generic initial values would answer another question.
SYMIDENT_MODELS = {
    "duffing": ({"x": "v", "v": "(u - b*v - k*x - k3*x^3)/m"}, {"x": "0", "v": "1"}),
    "bergman": ({"G": "-p1*(G - Gb) - X*G + w*M", "X": "-p2*X + p3*(I - Ib)",
                 "I": "-n*(I - Ib) + u/VI", "M": "-M/meal_tau"},
                {"G": "140", "X": "0", "I": "Ib", "M": "0"}),
    "gain_product": ({"x": "v", "v": "a*b*u - c*v - k*x"}, {"x": "0", "v": "1.3"}),
}


def _config(plant_name):
    if plant_name == "duffing":
        return load_config("sweeps/duffing.yaml", {"simulation.t_end": 10.0})
    if plant_name == "bergman":
        return load_config("sweeps/bergman.yaml", {"simulation.t_end": 300.0})
    from fpijax import register

    register(_gain_product_plant(), replace=True)
    return load_config(None, {"plant.type": "gain_product"})


def _symident_directions(plant_name):
    """[(support, {parameter: weight} or None)] of symident's non-identifiable directions."""
    symident = pytest.importorskip("symident")
    odes, initial = SYMIDENT_MODELS[plant_name]
    model = symident.Model(odes=odes, observables={"y": odes and list(odes)[0]},
                           known_inputs=["u"], trafo=initial)
    found = symident.detect(model)
    out = []
    for sym in found.symmetries:
        weights = sym.get("weights")
        out.append((list(sym["support"]),
                    {k: float(v) for k, v in weights.items()} if weights else None))
    return out


def _check_agreement(plant_name):
    config = _config(plant_name)
    result = fpijax.identifiability(config, loop="open", measure=["y"])
    assert result.ok
    studied = {k.split(".", 1)[1]: k for k in result.keys}
    # symident's initial values are fpijax's own (its first state of the floor run).
    odes, initial = SYMIDENT_MODELS[plant_name]
    run = fpijax.run(floor_config(config))
    for state, value in initial.items():
        number = float(config.get(f"plant.{value}")) if value.isidentifier() else float(value)
        assert float(run.traces[state][0]) == pytest.approx(number, rel=1e-12, abs=1e-12)
    directions = _symident_directions(plant_name)
    for support, weights in directions:
        keys = [studied[p] for p in support if p in studied]
        for key in keys:  # each one not learnable: sd ∞ or compensated (γ ≥ 10)
            assert (result.sd[key] == math.inf or result.partner_gamma[key] >= 10
                    or not result.effect[key]), (plant_name, key, result.sd[key])
        acting = [k for k in keys if result.effect[k]]
        if weights and len(acting) >= 2:  # the same combination, on the acting parameters
            w = np.array([weights[k.split(".", 1)[1]] for k in acting])
            w = w / np.linalg.norm(w)
            best = 0.0
            for d in result.invisible:
                u = np.array([d["coefficients"].get(k, 0.0) for k in acting])
                if np.linalg.norm(u) > 0:
                    best = max(best, abs(u @ w) / np.linalg.norm(u))
            assert best > 0.99, (plant_name, support, result.invisible)
    return result, directions


def test_structural_gain_product_open_loop():
    """symident finds a·b (ln a − ln b free); the replay finds the same direction, sd ∞."""
    result, directions = _check_agreement("gain_product")
    assert [sorted(s) for s, _ in directions] == [["a", "b"]]
    assert result.sd["plant.a"] == math.inf and result.sd["plant.b"] == math.inf
    assert any(d["learns"] == "a·b" for d in result.invisible)
    # c and k are structurally identifiable: finite sd (a single sine frequency makes them
    # practically collinear with a·b, so their sd is large: not what symident speaks of).
    assert math.isfinite(result.sd["plant.c"]) and math.isfinite(result.sd["plant.k"])


@pytest.mark.slow
def test_structural_duffing_open_loop():
    """Duffing is structurally identifiable from its own start: symident finds nothing
    (the replay's m, k collinearity at the resonant sine is practical, not structural)."""
    _, directions = _check_agreement("duffing")
    assert directions == []


@pytest.mark.slow
def test_structural_bergman_open_loop():
    """symident: Ib, w and meal_tau alone, and Ib, p3, VI together; the replay: Ib, w,
    meal_tau without measurable effect, ln p3 + ln VI invisible (p3/VI learned)."""
    result, directions = _check_agreement("bergman")
    supports = sorted(sorted(s) for s, _ in directions)
    assert ["Ib", "VI", "p3"] in supports and ["w"] in supports
    assert any(d["learns"] in ("p3/VI", "VI/p3") for d in result.invisible)


def test_figure_marks_collinear_pairs():
    """The heat map holds log10 γ of each pair (symmetric, NaN diagonal) and outlines
    exactly the pairs with γ ≥ 10; one sensitivity panel per measured component."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.patches import Rectangle

    from fpijax.analysis._identifiability_result import IdentifiabilityResult
    from fpijax.plots import plot_collinearity, plot_identifiability

    rng = np.random.default_rng(1)
    n, keys = 300, ("plant.m", "plant.b", "plant.k", "plant.k3")
    base = rng.normal(size=(n, 3))
    cols = np.stack([base[:, 0], base[:, 1], base[:, 0] + 0.02 * base[:, 2], base[:, 2]], 1)
    a = _fisher.analyse(cols, keys)
    sens = cols.reshape(n // 2, 2, 4)
    result = IdentifiabilityResult(
        config=load_config("sweeps/duffing.yaml"), loop="closed", measure=("y", "Q"),
        components=("x", "Q"), keys=keys, status="ok", sd=a["sd"], delta=a["delta"],
        effect=a["effect"], partner=a["partner"], partner_gamma=a["partner_gamma"],
        learnable=a["learnable"], gamma=a["gamma"], pairs=a["pairs"], triple=a["triple"],
        invisible=a["invisible"], sigma={"x": 1.0, "Q": 1.0}, base=dict.fromkeys(keys, 1.0),
        t=np.arange(n // 2) * 0.1, sens=sens, mask=np.ones(n // 2, bool))
    ax = plot_collinearity(result)
    grid = ax.images[0].get_array()
    expected = np.full((4, 4), np.nan)
    for (p, q), g in a["pairs"].items():
        i, j = keys.index(p), keys.index(q)
        expected[i, j] = expected[j, i] = np.log10(g)
    np.testing.assert_allclose(np.ma.filled(grid, np.nan), expected, rtol=1e-12)
    outlined = sorted((int(r.get_y() + 0.5), int(r.get_x() + 0.5)) for r in ax.patches
                      if isinstance(r, Rectangle))
    marked = sorted((i, j) for i in range(4) for j in range(4)
                    if i != j and 10 ** expected[i, j] >= 10)
    assert outlined == marked == [(0, 2), (2, 0)]
    fig = plot_identifiability(result)
    assert len(fig.axes) == 2 + 1 + 1  # two signal panels, the map, its colour bar
    fpijax.plots.close(fig)


@pytest.mark.slow
def test_rank_identifiability_columns_and_suggestion(tmp_path):
    """rank(..., identifiability=True) on bergman: its columns are identifiability()'s own
    numbers, and the measurement it suggests for p3 (I) does make p3 learnable when added."""
    result = fpijax.rank("sweeps/bergman.yaml", identifiability=True)
    cols = result.info["identifiability"]["columns"]
    direct = fpijax.identifiability("sweeps/bergman.yaml")
    for key, c in cols.items():
        if key in direct.sd:
            assert c["sd"] == pytest.approx(direct.sd[key], rel=1e-9)
            assert c["learnable"] == direct.learnable[key]
    assert cols["plant.p3"]["learnable"] is False
    state = cols["plant.p3"]["suggestion"]
    assert state is not None
    added = fpijax.identifiability("sweeps/bergman.yaml", measure=["y", "Q", state])
    assert added.learnable["plant.p3"]
    data = json.loads(result.save(tmp_path / "r").joinpath("rank.json").read_text())
    assert data["identifiability"]["columns"]["plant.w"]["sd"] == "inf"

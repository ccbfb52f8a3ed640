"""A declaration is its content: the same content is the same declaration (a notebook cell
re-runs), other content replaces it with a warning and never reuses the old one's programs.
The references are independent: a fresh declaration under another name, a fresh process."""

import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import fpijax
from fpijax._content import ContentChangedWarning, content_hash
from readme_example import README, example_source

LAW_FILE = textwrap.dedent(
    """
    import fpijax
    from fpijax.laws import rotation

    GAIN_SCALE = {scale}


    def _scaled(p):
        return rotation.LAW.param_type(lam=p.lam * GAIN_SCALE, D=p.D)


    def update(state, r_des, p, n, tau):
        return rotation.update(state, r_des, _scaled(p), n, tau)


    LAW = fpijax.Law(name="{name}", init=rotation.init, update=update,
                     observe=rotation.observe, params={{"lam": rotation.LAW.params["lam"]}},
                     uses=("D",))
    """
)


def _declare(source: str, filename: str = "<cell>") -> dict:
    namespace: dict = {"__name__": "__main__"}
    exec(compile(source, filename, "exec"), namespace)
    return namespace


def test_the_same_source_twice_has_one_content_and_an_edit_another():
    a = _declare(LAW_FILE.format(scale=1.0, name="c_law"))["LAW"]
    b = _declare("\n\n" + LAW_FILE.format(scale=1.0, name="c_law"), "elsewhere.py")["LAW"]
    assert a is not b
    assert content_hash(a) == content_hash(b)  # file names and line numbers are no content
    # A module global a helper function reads is content (the GAIN_SCALE edit).
    c = _declare(LAW_FILE.format(scale=0.3, name="c_law"))["LAW"]
    assert content_hash(c) != content_hash(a)
    # A Param's range is content too.
    lam = a.params["lam"]
    d = fpijax.Law(name="c_law", init=a.init, update=a.update, observe=a.observe,
                   params={"lam": fpijax.Param(lam.default, lam.unit, lam.low, 2 * lam.high)},
                   uses=("D",))
    assert content_hash(d) != content_hash(a)


def test_content_is_the_same_in_another_process(tmp_path):
    path = tmp_path / "c_law_file.py"
    path.write_text(LAW_FILE.format(scale=1.0, name="c_law"))
    here = _declare(path.read_text(), str(path))["LAW"]
    script = (f"import runpy; from fpijax._content import content_hash; "
              f"print(content_hash(runpy.run_path({str(path)!r})['LAW']))")
    other = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           timeout=120, env={**__import__("os").environ, "PYTHONHASHSEED": "7"})
    assert other.returncode == 0, other.stderr
    assert other.stdout.strip() == content_hash(here)


def _cell(source: str) -> str:
    """The README's pendulum cell with short runs (a smaller grid and horizon)."""
    short = source.replace('"t_end": 5.0', '"t_end": 1.0').replace('"num": 7', '"num": 3')
    assert short != source
    return short


def _results(namespace) -> tuple:
    return (namespace["adaptive"].summary["sigma_d_max"], namespace["fixed"].summary["error_max"],
            np.asarray(namespace["grid"].summary["sigma_d_max"]))


@pytest.mark.slow  # three runs and a sweep of the cell, each compiled
def test_the_readme_pendulum_cell_re_runs_and_an_edited_one_gives_its_own_numbers():
    source = _cell(example_source())
    first = _declare(source, str(README))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # unchanged: accepted silently
        again = _declare(source, str(README))
    assert again["pendulum"] is not first["pendulum"]
    assert fpijax.register(again["pendulum"]) is first["pendulum"]  # one declaration
    for x, y in zip(_results(first), _results(again)):
        np.testing.assert_array_equal(x, y)
    # Edit one constant of the vector field (a longer rod's inertia) and run the cell again.
    edited = source.replace("(p.m * p.l**2)", "(p.m * p.l**2 * 1.5)")
    assert edited != source
    with pytest.warns(fpijax.RedeclarationWarning, match="'pendulum'") as record:
        changed = _declare(edited, str(README))
    assert sum(issubclass(w.category, fpijax.RedeclarationWarning) for w in record) == 1
    assert fpijax.plants.get_plant("pendulum") is changed["pendulum"]
    # The reference: the edited declaration under a name nothing ran before.
    fresh = _declare(edited.replace('name="pendulum"', 'name="pendulum_edit_ref"')
                     .replace('"type": "pendulum"', '"type": "pendulum_edit_ref"'), "<ref>")
    for x, y, old in zip(_results(changed), _results(fresh), _results(first)):
        np.testing.assert_array_equal(x, y)
        assert not np.array_equal(x, old)


K_SOURCE = textwrap.dedent(
    """
    import jax.numpy as jnp
    import fpijax

    STIFFNESS = 1.0

    def field(s, u, p):
        x, v = s
        return (v, u - STIFFNESS * p.k * x - 0.1 * v)

    PLANT = fpijax.Plant(
        name="{name}", states=("x", "v"), order=2,
        params={{"k": fpijax.Param(1.0, "N/m", 0.0, 10.0)}},
        vector_field=field, output=lambda s, p: s[0],
        defaults={{"nominal": {{"kind": "sine", "amplitude": 0.2, "omega": 1.0, "offset": 0.0}},
                   "simulation": {{"t_end": 0.5}}}},
    )
    """
)


def test_a_global_assigned_after_a_run_is_caught_and_compiled_again():
    cell = _declare(K_SOURCE.format(name="c_spring"))
    config = {"plant": {"type": cell["PLANT"], "k": 2.0}, "controller": {"adaptive": False}}
    before = fpijax.run(config).summary["error_max"]
    cell["STIFFNESS"] = 3.0  # the user assigns the global the field reads
    with pytest.warns(ContentChangedWarning, match="'c_spring'"):
        after = fpijax.run(config).summary["error_max"]
    ref = _declare(K_SOURCE.format(name="c_spring_ref").replace("STIFFNESS = 1.0",
                                                                "STIFFNESS = 3.0"))
    want = fpijax.run({**config, "plant": {"type": ref["PLANT"], "k": 2.0}}).summary["error_max"]
    assert after == want and after != before

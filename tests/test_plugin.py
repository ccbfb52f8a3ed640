"""``--plugin FILE.py``: a user's file declares what a config names, on every command; a
file that fails is refused with its own traceback; and its content is what resume and the
compile cache compare, across processes (the GAIN_SCALE edit of a law, a plant, a nominal)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

# Each declaration reads a module global through a helper: the edit a user makes.
PLUGINS = {
    "law": textwrap.dedent(
        """
        import fpijax
        from fpijax.laws import rotation

        GAIN_SCALE = 1.0


        def _scaled(p):
            return rotation.LAW.param_type(lam=p.lam * GAIN_SCALE, D=p.D)


        def update(state, r_des, p, n, tau):
            return rotation.update(state, r_des, _scaled(p), n, tau)


        LAW = fpijax.Law(name="plug_law", init=rotation.init, update=update,
                         observe=rotation.observe,
                         params={"lam": rotation.LAW.params["lam"]}, uses=("D",))
        """
    ),
    "plant": textwrap.dedent(
        """
        import fpijax

        GAIN_SCALE = 1.0


        def _spring(p, x):
            return GAIN_SCALE * p.k * x


        def field(s, u, p):
            x, v = s
            return (v, (u - _spring(p, x) - 0.2 * v) / p.m)


        PLANT = fpijax.Plant(
            name="plug_plant", states=("x", "v"), order=2,
            params={"m": fpijax.Param(1.0, "kg", 0.0, 10.0, positive=True),
                    "k": fpijax.Param(4.0, "N/m", 0.0, 100.0)},
            vector_field=field, output=lambda s, p: s[0],
            defaults={"nominal": {"kind": "sine", "amplitude": 0.2, "omega": 1.0,
                                  "offset": 0.0},
                      "controller": {"Lambda": 6.0}},
        )
        """
    ),
    "nominal": textwrap.dedent(
        """
        import jax.numpy as jnp
        import fpijax

        GAIN_SCALE = 1.0


        def _amplitude(p):
            return GAIN_SCALE * p.a


        NOMINAL = fpijax.Nominal.from_function(
            "plug_nominal", lambda t, p: _amplitude(p) * jnp.sin(t),
            {"a": fpijax.Param(0.1, "{y}", 0.0, 1.0)},
        )
        """
    ),
}
SECTIONS = {
    "law": "controller:\n  law: plug_law\n",
    "plant": "plant:\n  type: plug_plant\n",
    "nominal": "nominal:\n  kind: plug_nominal\n",
}
# Six points in chunks of 2 (and the floor point): four chunk files.
SWEEP = "simulation:\n  t_end: 0.3\nsweep:\n  plant.m2: {start: 0.5, stop: 2.0, num: 6}\n"
PLANT_SWEEP = "simulation:\n  t_end: 0.3\nsweep:\n  plant.m: {start: 0.5, stop: 2.0, num: 6}\n"


def fpijax_cli(*args, env, cwd=REPO, timeout=600):
    return subprocess.run([sys.executable, "-m", "fpijax.cli", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def env(tmp_path):
    return {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}


def files(tmp_path, kind, scale=1.0):
    plugin, config = tmp_path / f"my_{kind}.py", tmp_path / f"{kind}.yaml"
    plugin.write_text(PLUGINS[kind].replace("GAIN_SCALE = 1.0", f"GAIN_SCALE = {scale}"))
    sweep = PLANT_SWEEP if kind == "plant" else SWEEP
    config.write_text(SECTIONS[kind] + sweep)
    return plugin, config


def test_a_plugin_that_fails_is_refused_with_its_traceback(tmp_path, env):
    bad = tmp_path / "broken_plugin.py"
    bad.write_text("import fpijax\n\n\ndef helper():\n    return undefined_name\n\n\nhelper()\n")
    proc = fpijax_cli("check", "sweeps/m2.yaml", "--plugin", bad, env=env)
    assert proc.returncode == 2
    assert proc.stderr.startswith("fpijax: error: --plugin")
    assert "NameError" in proc.stderr and "undefined_name" in proc.stderr
    assert f'File "{bad}", line 5, in helper' in proc.stderr  # the user's frame, the line
    assert "importlib" not in proc.stderr  # the import machinery is left out
    missing = fpijax_cli("keys", "--plugin", tmp_path / "nonesuch.py", env=env)
    assert missing.returncode == 2 and "nonesuch.py" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_the_readme_pendulum_runs_from_the_cli_through_a_plugin(tmp_path, env):
    from readme_example import example_source

    source = example_source()
    (tmp_path / "pendulum.py").write_text(source[: source.index("# The controller's model")])
    (tmp_path / "pendulum.yaml").write_text("plant:\n  type: pendulum\n  m: 1.3\n"
                                            "simulation:\n  t_end: 0.5\n")
    keys = fpijax_cli("keys", "--plant", "pendulum", "--plugin", tmp_path / "pendulum.py",
                      env=env)
    assert keys.returncode == 0, keys.stderr
    assert "plant.l" in keys.stdout
    run = fpijax_cli("run", tmp_path / "pendulum.yaml", "--plugin", tmp_path / "pendulum.py",
                     "--out", tmp_path / "r", env=env)
    assert run.returncode == 0, run.stderr
    import yaml

    import fpijax

    assert yaml.safe_load((tmp_path / "r" / "config.yaml").read_text())["plant"]["type"] == (
        "pendulum")
    # The same loop as the library's, in this process, from the same declaration.
    namespace: dict = {}
    exec(compile((tmp_path / "pendulum.py").read_text(), "pendulum.py", "exec"), namespace)
    want = fpijax.run({"plant": {"type": namespace["pendulum"], "m": 1.3},
                       "simulation": {"t_end": 0.5}}).summary["sigma_d_max"]
    got = json.loads((tmp_path / "r" / "summary.json").read_text())["sigma_d_max"]
    np.testing.assert_allclose(got, float(want), rtol=1e-12)


def _summary(out):
    with np.load(out / "summary.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.mark.slow  # three CLI processes; the same-process edit stays fast (test_content.py)
def test_an_edited_plugin_file_gives_new_numbers_in_a_new_process(tmp_path, env):
    """The same edit across processes: the warm cache never answers for the old body."""
    plugin, config = files(tmp_path, "law")
    first = fpijax_cli("sweep", config, "--plugin", plugin, "--out", tmp_path / "a", env=env)
    assert first.returncode == 0, first.stderr
    plugin.write_text(plugin.read_text().replace("GAIN_SCALE = 1.0", "GAIN_SCALE = 0.3"))
    edited = fpijax_cli("sweep", config, "--plugin", plugin, "--out", tmp_path / "b", env=env)
    assert edited.returncode == 0, edited.stderr
    cold = {**env, "FPIJAX_CACHE_DIR": str(tmp_path / "cold-cache")}  # the reference
    ref = fpijax_cli("sweep", config, "--plugin", plugin, "--out", tmp_path / "c", env=cold)
    assert ref.returncode == 0, ref.stderr
    a, b, c = (_summary(tmp_path / d) for d in "abc")
    np.testing.assert_array_equal(b["sigma_d_max"], c["sigma_d_max"])
    assert not np.array_equal(a["sigma_d_max"], b["sigma_d_max"])
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    law = manifest["declarations"]["controller.law"]
    assert law["name"] == "plug_law" and law["origin"] == "plug-in file"
    assert law["path"] == str(plugin.resolve())
    assert manifest["declarations"]["plant.type"]["origin"] == "shipped"


def _interrupted(tmp_path, kind, env):
    """A sweep of the plug-in ``kind``, SIGKILLed once 2 of its 4 chunks are saved."""
    plugin, config = files(tmp_path, kind)
    out = tmp_path / "r"
    victim = subprocess.Popen(
        [sys.executable, "tests/held_cli.py", "chunks=2", "sweep", str(config), "--plugin",
         str(plugin), "--out", str(out), "--batch-size", "2"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        held = any(line.strip() == "held" for line in victim.stdout)
        assert held, victim.stderr.read()
        victim.send_signal(signal.SIGKILL)
    finally:
        victim.kill()
        victim.wait(timeout=30)
    return plugin, config, out


@pytest.mark.parametrize("kind", ["law", pytest.param("plant", marks=pytest.mark.slow),
                                  pytest.param("nominal", marks=pytest.mark.slow)])
def test_resume_refuses_an_edited_declaration_naming_it_and_both_hashes(tmp_path, env, kind):
    from fpijax._content import content_hash
    from fpijax.config._register import load_plugin

    plugin, config, out = _interrupted(tmp_path, kind, env)
    plan = json.loads((out / "chunks" / "plan.json").read_text())
    key = {"law": "controller.law", "plant": "plant.type", "nominal": "nominal.kind"}[kind]
    recorded = plan["declarations"][key]
    assert recorded["name"] == f"plug_{kind}" and recorded["origin"] == "plug-in file"
    before = recorded["content"]
    plugin.write_text(plugin.read_text().replace("GAIN_SCALE = 1.0", "GAIN_SCALE = 0.3"))
    (after_decl,) = load_plugin(plugin)
    after = content_hash(after_decl)
    assert after != before
    proc = fpijax_cli("sweep", config, "--plugin", plugin, "--out", out, "--resume", env=env)
    assert proc.returncode == 2, proc.stderr
    assert f"'plug_{kind}'" in proc.stderr and key in proc.stderr
    assert before[:16] in proc.stderr and after[:16] in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (out / "summary.npz").exists()  # nothing mixed
    # Restored, the same file resumes and finishes.
    plugin.write_text(plugin.read_text().replace("GAIN_SCALE = 0.3", "GAIN_SCALE = 1.0"))
    done = fpijax_cli("sweep", config, "--plugin", plugin, "--out", out, "--resume", env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "manifest.json").read_text())["resumed_chunks"] == 2

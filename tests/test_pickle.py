"""Everything pickles and copies: configs, declarations (by reference where fpijax ships them,
by value where they are a script's), every result. After a round trip each compares equal
to what it copied (arrays with NaN where a point diverged: equal_nan)."""

import copy
import dataclasses
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import fpijax
from fpijax._content import content_hash
from fpijax.plants import get_plant

SHORT = {"simulation": {"t_end": 0.3}}


def same(a, b, path="value"):
    """Deep equality of two results' values: arrays with NaN equal to NaN."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, dict) or hasattr(a, "keys") and hasattr(a, "__getitem__"):
        assert sorted(map(str, a.keys())) == sorted(map(str, b.keys())), path
        for k in a.keys():
            same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]")
    elif hasattr(a, "shape") and hasattr(a, "dtype"):
        assert np.asarray(a).shape == np.asarray(b).shape, path
        assert np.array_equal(np.asarray(a), np.asarray(b),
                              equal_nan=np.asarray(a).dtype.kind in "fc"), path
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), path
    elif isinstance(a, (fpijax.Plant, fpijax.Law, fpijax.Kinematic, fpijax.Nominal)):
        assert content_hash(a) == content_hash(b), path
    else:
        assert a == b, path


def round_trips(value):
    """The value after pickle and after deepcopy."""
    return pickle.loads(pickle.dumps(value)), copy.deepcopy(value)


def test_a_config_and_its_sections_pickle_and_copy():
    config = fpijax.load_config("sweeps/m2.yaml")
    assert copy.copy(config.plant) == config.plant  # was a RecursionError
    for back in round_trips(config):
        assert back == config and back.keys == config.keys
        assert back.plant_type is config.plant_type  # shipped: by reference
        assert back.keys["controller.response"].check("start") is None


def test_shipped_declarations_pickle_by_reference():
    for decl in (get_plant("two_mass"), fpijax.laws.get_law("rfpt"),
                 fpijax.kinematics.get_kinematic("sliding"), fpijax.nominals.get_nominal("vdp")):
        for back in round_trips(decl):
            assert back is decl


def test_results_pickle_and_copy_and_compare_equal():
    results = [
        fpijax.run(SHORT),
        fpijax.sweep({**SHORT, "sweep": {"plant.m2": {"values": [0.5, 1e6]}}}),  # 1e6: NaN
        fpijax.simulate(get_plant("duffing"), fpijax.nominals.get_nominal("sine"),
                        law=fpijax.laws.get_law("rotation"),
                        kinematic=fpijax.kinematics.get_kinematic("backstepping"),
                        t_end=0.2, nominal_params={"amplitude": 0.1, "omega": 1.0,
                                                   "offset": 0.0}),
    ]
    for result in results:
        for back in round_trips(result):
            same(result, back, type(result).__name__)


@pytest.mark.slow  # four analyses, each compiled
def test_the_analyses_results_pickle_and_copy():
    from fpijax.analysis._gsa import gsa
    from fpijax.analysis._identify import identify
    from fpijax.analysis._sensitivity import sensitivity

    pm = {"relative": [0.7, 1.3]}
    results = [
        fpijax.rank({"plant": {"type": "arm2"}, "simulation": {"t_end": 0.2}}),
        sensitivity(None, keys=["plant.m2"], summaries=["sigma_d_rms"],
                    **{"simulation.t_end": 0.2}),
        identify({"model": {"m2": 1.3}, "simulation": {"t_end": 0.2},
                  "identify": {"params": ["model.m2"], "steps": 5}}, with_sensitivity=False),
        gsa({"simulation": {"t_end": 0.2}, "gsa": {"samples": 8, "method": "morris",
             "params": {"plant.m1": pm, "plant.m2": pm}, "outputs": ["sigma_d_max"]}}),
    ]
    for result in results:
        for back in round_trips(result):
            same(result, back, type(result).__name__)


MAIN = textwrap.dedent(
    """
    import copy, pickle, subprocess, sys
    import numpy as np
    from readme_example import example_source

    source = example_source().replace('"t_end": 5.0', '"t_end": 0.5')
    source = source[: source.index("adaptive = ")]
    exec(compile(source, "__main__", "exec"), globals())  # the README's pendulum, here
    assert pendulum_field.__module__ == "__main__"

    import fpijax
    from fpijax._content import content_hash

    config = fpijax.load_config({"plant": {"type": pendulum, "m": 1.3}})
    result = fpijax.run(config)
    blob = pickle.dumps((pendulum, config, result))
    assert copy.deepcopy(pendulum) is pendulum  # the registered one: the same content
    # Another process, which never declared it, loads all three and runs the config again.
    child = (
        "import pickle, sys\\n"
        "import numpy as np\\n"
        "import fpijax\\n"
        "from fpijax._content import content_hash\\n"
        "plant, config, result = pickle.loads(sys.stdin.buffer.read())\\n"
        "again = fpijax.run(config).summary\\n"
        "assert np.array_equal(again['error_max'], result.summary['error_max'])\\n"
        "print(content_hash(plant), content_hash(config.plant_type))\\n"
    )
    out = subprocess.run([sys.executable, "-c", child], input=blob, capture_output=True,
                         check=True, timeout=600).stdout.decode().split()
    assert out == [content_hash(pendulum)] * 2, out
    print("ok")
    """
)


def test_the_readme_pendulum_declared_in_main_pickles_by_value(tmp_path):
    script = tmp_path / "main_pendulum.py"
    script.write_text(MAIN)
    tests = os.path.dirname(os.path.abspath(__file__))
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join([tests, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().endswith("ok")

"""The XLA options fpijax compiles with (issue 18): 512-bit vectors on AVX-512 only, passed
per compile, and part of the cache key, the resume plan and the pre-flight facts."""

import json
from pathlib import Path

import numpy as np
import pytest

from fpijax.batch import _compile_options as co
from fpijax.batch import _program_key as program_key

AVX2 = "flags\t\t: fpu vme de pse tsc msr pae mce cx8 sse sse2 ssse3 fma sse4_1 sse4_2 avx avx2"
AVX512 = AVX2 + " avx512f avx512dq avx512cd avx512bw avx512vl"


def test_avx512_gets_the_512_bit_preference_and_avx2_nothing():
    assert co.choose(AVX2) == {}
    assert co.choose(AVX512) == {"xla_cpu_prefer_vector_width": 512}
    assert co.choose("avx512f") == {"xla_cpu_prefer_vector_width": 512}  # flag words alone
    assert co.choose("flags : avx512fx avx512_bf16") == {}  # other words are not AVX-512F
    assert co.choose(AVX512, machine="aarch64") == {}
    assert co.compile_options("gpu") == {}  # a CPU option is no other backend's


def test_the_options_follow_the_hosts_flags_and_xla_accepts_them(monkeypatch):
    # What compile_options() reads is the host's flag line: each flag set gives its options.
    monkeypatch.setattr(co.platform, "machine", lambda: "x86_64")
    for flags, want in ((AVX512, co.AVX512_OPTIONS), (AVX2, {})):
        monkeypatch.setattr(co, "cpu_flags", lambda flags=flags: flags)
        assert co.compile_options() == want
    monkeypatch.undo()
    # This host's options compile a program (XLA refuses an option it does not know), and
    # the program's numbers are those without them.
    import jax
    import jax.numpy as jnp

    x = jnp.linspace(0.0, 1.0, 1024)
    f = jax.jit(lambda v: jnp.sin(v) * v)
    compiled = f.lower(x).compile(compiler_options=co.compile_options() or None)
    np.testing.assert_allclose(compiled(x), f(x), rtol=1e-12)  # a few ulps of another width


def fake_avx512(monkeypatch):
    monkeypatch.setattr(co, "cpu_flags", lambda: AVX512)
    monkeypatch.setattr(co.platform, "machine", lambda: "x86_64")


def test_the_options_enter_the_cache_inputs_and_the_plan(monkeypatch):
    before_settings, before_inputs = program_key.build_settings(), program_key.build_inputs()
    monkeypatch.setattr(co, "compile_options", lambda platform_name="cpu": dict(co.AVX512_OPTIONS))
    after_settings, after_inputs = program_key.build_settings(), program_key.build_inputs()
    assert json.loads(after_settings["compile options"]) == co.AVX512_OPTIONS
    assert after_settings["compile options"] != before_settings["compile options"]
    changed = {k for k in after_inputs if after_inputs[k] != before_inputs[k]}
    assert changed == {"compile options"}  # the cache key digests these inputs

    from fpijax.io._resume import versions

    assert json.loads(versions()["compile options"]) == co.AVX512_OPTIONS


def test_a_resume_refuses_chunks_of_other_compile_options(tmp_path, monkeypatch):
    from test_trust import interrupted

    from fpijax.io._resume import ChunkStore
    from fpijax.config._load import load_config
    from fpijax.io._results import ResultsError

    cfg = load_config("sweeps/m2.yaml", {"simulation.t_end": 0.2})
    interrupted(tmp_path / "out", cfg)
    ChunkStore.open(tmp_path / "out", cfg, resume=True)
    fake_avx512(monkeypatch)
    with pytest.raises(ResultsError, match="compile options"):
        ChunkStore.open(tmp_path / "out", cfg, resume=True)


def test_workers_with_other_compile_options_do_not_mix(monkeypatch):
    """A Dask worker whose CPU gets other options (or another vector width) is refused."""
    from fpijax.batch import _dask

    fake_avx512(monkeypatch)
    monkeypatch.setattr(co, "cpu_flags", lambda: AVX2)
    mine = _dask.build_facts()
    fake_avx512(monkeypatch)
    theirs = _dask.build_facts()
    said = _dask._disagreement(mine, theirs, "w")
    assert "compile options" in said and "xla_cpu_prefer_vector_width" in said
    assert (mine["CPU vector width"], theirs["CPU vector width"]) == ("256", "512")


def test_the_sweep_compiles_with_the_chosen_options(monkeypatch):
    """The chosen options reach each compile of fpijax's program (and the manifest says
    them); on an AVX2 host XLA accepts the 512-bit preference and the bits stay the same."""
    import jax

    import fpijax

    seen = []
    original = jax.stages.Lowered.compile

    def spy(self, compiler_options=None, **kw):
        seen.append(compiler_options)
        return original(self, compiler_options, **kw)

    cfg = {"plant": {"type": "two_mass"}, "simulation": {"t_end": 0.04},
           "sweep": {"plant.m2": {"values": [0.8, 1.6]}}}
    plain = fpijax.sweep(cfg)
    monkeypatch.setattr(jax.stages.Lowered, "compile", spy)
    monkeypatch.setattr(co, "compile_options", lambda platform_name="cpu": dict(co.AVX512_OPTIONS))
    wide = fpijax.sweep(cfg)
    assert co.AVX512_OPTIONS in seen  # a new program: the options are in its memo key
    assert wide.manifest["compile_options"] == co.AVX512_OPTIONS
    for name, value in plain.summary.items():
        np.testing.assert_allclose(wide.summary[name], value, rtol=1e-12, err_msg=name)


def test_the_slow_math_path_enters_the_cache_inputs(monkeypatch):
    """FPIJAX_SLOW_MATH traces another program (libm, plain sums): a binary compiled under one
    setting is never reused under the other."""
    monkeypatch.delenv("FPIJAX_SLOW_MATH", raising=False)
    before = program_key.build_inputs()
    monkeypatch.setenv("FPIJAX_SLOW_MATH", "1")
    after = program_key.build_inputs()
    assert {k for k in after if after[k] != before[k]} == {"FPIJAX_SLOW_MATH"}

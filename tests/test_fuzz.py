"""A config fuzzer: mutated keys, types, magnitudes and YAML structures, fed to
``fpijax check`` and ``fpijax run`` in-process on tiny horizons.

Every example must end with exit code 0 or 2, never an uncaught exception or a traceback,
with a short message on refusal, and nothing written when refused: the ``--out`` directory
does not exist after exit 2, and the working directory is unchanged.

The default profile (CI) is derandomized: a fixed set of examples, under a minute. The
larger profile is random and marked slow; it runs where ``FPIJAX_SLOW_FUZZ=1``::

    FPIJAX_SLOW_FUZZ=1 python -m pytest -p no:benchmark -m slow tests/test_fuzz.py
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fpijax._yaml import dumps
from fpijax.cli import main
from fpijax.config._load import load_config

PLANTS = ("two_mass", "duffing", "arm2", "bergman")
KIND_BASES = {  # a valid nominal section for each kind (any plant)
    "vdp": {"kind": "vdp"},
    "sine": {"kind": "sine", "amplitude": 0.1, "omega": 1.0, "offset": 0.0},
    "approach": {"kind": "approach", "start": 0.0, "target": 0.1, "tau": 1.0},
}
SECTIONS = ("plant", "model", "nominal", "controller", "simulation", "initial")
TINY = {"t_end": 0.01, "dt": 1.0e-3}  # ten cycles, whatever the plant's time unit
SLOW = bool(os.environ.get("FPIJAX_SLOW_FUZZ"))
MESSAGE_LIMIT = 2000  # characters of stderr on a refusal

_SPECS = {plant: load_config({"plant": {"type": plant}}).keys for plant in PLANTS}
_KEYS = {plant: sorted(specs) for plant, specs in _SPECS.items()}
ALL_KEYS = sorted(
    {k for keys in _KEYS.values() for k in keys}
    | {f"nominal.{k}" for base in KIND_BASES.values() for k in base}
)
BOGUS_KEYS = (
    "plant.m3",
    "plant.",
    "controller.lambda",
    "simulation.T_end",
    "model.b1",
    "initial.q9",
    "nominal.kind.x",
    "x" * 300,
    "plant.m2.x",
    "",
    "1",
    "null",
)


# --- values -------------------------------------------------------------------------------

# fmt: off
MAGNITUDES = st.sampled_from([
    0.0, -0.0, 5e-324, 1e-320, 1e-300, 1e-12, 1e-9, 1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 3.0, 10.0,
    100.0, 1e3, 1e4, 1e6, 1e9, 1e12, 1e15, 1e20, 1e30, 1e100, 1e300, 1e308, -1e-9, -0.5, -1.0,
    -1e6, -1e30, -1e308, math.inf, -math.inf, math.nan,
])
INTEGERS = st.one_of(
    st.integers(-5, 1005),
    st.sampled_from([2**31, 2**53 + 1, 2**63 - 1, 2**63, 2**64, -(2**63) - 1, 10**30, 10**300]),
)
TEXTS = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["1:30", "010", "1_000", "yes", "no", "on", "off", "y", ".inf", "1e5",
                     "0x10", "0o7", "nan", "", "~", "null", "true", "average", "start",
                     "rotation", "rfpt", "vdp", "sine", "approach", "two_mass", "bergman",
                     "x" * 5000]),
)
SCALARS = st.one_of(MAGNITUDES, st.floats(), INTEGERS, st.booleans(), st.none(), TEXTS)
VALUES = st.one_of(
    SCALARS,
    st.lists(st.one_of(MAGNITUDES, INTEGERS), max_size=6),
    st.lists(SCALARS, max_size=3),
    st.dictionaries(st.text(max_size=6), SCALARS, max_size=3),
)
# Scalars written into the YAML text as they are (not as dumped Python values): YAML 1.1
# leftovers, tags, aliases, broken syntax, huge literals.
RAW = st.sampled_from([
    "1:30", "1:30.5", "010", "0o10", "0x1F", "1_000", "1_0.5", "yes", "No", "ON", "~", "",
    ".inf", "-.Inf", ".NaN", "1e400", "-1e400", "2001-12-14", "!!binary aGVsbG8=",
    "!!python/none ''", "!!python/object:os.system {}", "!!set {a, b}", "!!timestamp 2001-12-14",
    "!!float '1.5'", "!!int 1.5", "!!str 3", "! 3", "!local 3", "*undefined", "&a 1", "[1, 2",
    "{a: 1", "'unterminated", '"\\x00"', '"\\ud800"', "7" * 5000, "0." + "1" * 5000,
    "1" * 400, "[" * 100 + "]" * 100, "{a: {b: {c: {d: {e: {f: 1}}}}}}", "|\n  text",
    ">-\n  folded", "[*undefined]", "<<", "? [1]\n  : 2", "\t1", "\x07", "\u202e1",
])
# fmt: on


@st.composite
def in_range(draw, spec):
    """A value that the key accepts, often at the ends of its range (the extremes that
    validation lets through must compute, or fail cleanly)."""
    span = spec.span
    if spec.kind == "bool":
        return draw(st.booleans())
    if spec.kind == "str":
        choices = [c.strip("'") for c in spec.allowed.split(", ")] if spec.allowed else []
        return draw(st.sampled_from(choices)) if choices else draw(TEXTS)
    if span is None:
        return draw(MAGNITUDES)
    if spec.kind == "int":
        return draw(
            st.one_of(
                st.sampled_from([int(span.low), int(min(span.high, 10**6))]),
                st.integers(int(span.low), int(min(span.high, 10**6))),
            )
        )
    value = draw(
        st.one_of(
            st.sampled_from(
                [span.low, span.high, spec.default if _is_float(spec.default) else span.high]
            ),
            st.floats(span.low, span.high, exclude_min=span.open_low),
        )
    )
    if span.open_low and value <= span.low:
        value = span.high
    if spec.kind == "vector" and spec.length > 1 and draw(st.booleans()):
        return [value] * spec.length
    return value


def _is_float(x):
    return isinstance(x, float) and math.isfinite(x)


def _nested(depth):
    out = 1.0
    for _ in range(depth):
        out = {"a": out}
    return out


# --- configs ------------------------------------------------------------------------------


@st.composite
def base_configs(draw):
    plant = draw(st.sampled_from(PLANTS))
    raw = {"name": "fuzz", "plant": {"type": plant}, "simulation": dict(TINY)}
    if draw(st.booleans()):
        raw["nominal"] = dict(draw(st.sampled_from(list(KIND_BASES.values()))))
    return raw


def _set(raw, key, value):
    section, _, name = key.partition(".")
    if not name:
        raw[section] = value
        return
    node = raw.get(section)
    if not isinstance(node, dict):
        node = raw[section] = {}
    node[name] = value


@st.composite
def mutations(draw, run=False):
    """A config mapping with 1 to 3 mutations, and raw YAML scalars to splice in."""
    raw = draw(base_configs())
    plant = raw["plant"]["type"]
    raw_scalars = {}
    for _ in range(draw(st.integers(1, 3))):
        op = draw(
            st.sampled_from(
                [
                    "key",
                    "key",
                    "key",
                    "valid",
                    "valid",
                    "raw",
                    "unknown",
                    "section",
                    "type",
                    "kind",
                    "delete",
                    "reserved",
                    "nested",
                ]
                + ["valid"] * (6 if run else 0)
            )
        )
        keys = st.one_of(st.sampled_from(_KEYS[plant]), st.sampled_from(ALL_KEYS))
        if op == "key":
            _set(raw, draw(keys), draw(VALUES))
        elif op == "valid":
            key = draw(
                st.sampled_from(
                    [
                        k
                        for k in _KEYS[plant]
                        if k
                        not in ("plant.type", "nominal.kind", "simulation.dt", "simulation.t_end")
                    ]
                )
            )
            _set(raw, key, draw(in_range(_SPECS[plant][key])))
        elif op == "raw":
            marker = f"RAW{len(raw_scalars)}MARK"
            raw_scalars[marker] = draw(RAW)
            _set(raw, draw(keys), marker)
        elif op == "unknown":
            _set(raw, draw(st.sampled_from(BOGUS_KEYS)), draw(SCALARS))
        elif op == "section":
            raw[
                draw(
                    st.sampled_from(
                        [*SECTIONS, "name", "description", "sweep", "gsa", "identify", "plnat"]
                    )
                )
            ] = draw(VALUES)
        elif op == "type":
            _set(raw, "plant.type", draw(st.one_of(st.sampled_from(PLANTS), SCALARS)))
        elif op == "kind":
            kind = draw(st.one_of(st.sampled_from(list(KIND_BASES)), SCALARS))
            raw["nominal"] = {
                **(KIND_BASES.get(kind, {}) if isinstance(kind, str) else {}),
                "kind": kind,
            }
        elif op == "delete":
            section = draw(st.sampled_from(SECTIONS))
            node = raw.get(section)
            if isinstance(node, dict) and node:
                node.pop(draw(st.sampled_from(sorted(node, key=str))))
            else:
                raw.pop(section, None)
        elif op == "reserved":
            raw[draw(st.sampled_from(["sweep", "gsa", "identify"]))] = draw(reserved(plant))
        else:
            raw[draw(st.sampled_from(["gsa", "identify", "description", "plant"]))] = _nested(
                draw(st.integers(1, 40))
            )
    if run:
        # Tiny horizons, whatever the mutations did (a refused shape is refused all the same).
        sim = raw.get("simulation")
        if isinstance(sim, dict):
            sim.update(TINY)
        raw.pop("sweep", None)
    return raw, raw_scalars


@st.composite
def reserved(draw, plant="two_mass"):
    """sweep/gsa/identify sections: plausible shapes with hostile values (grids stay small:
    a billion-point grid is a separate, non-fuzz test of the grid parser)."""
    key = draw(st.sampled_from(_KEYS[plant] + ["plant.m3", "simulation.dt"]))
    spec = draw(st.sampled_from(["range", "values", "relative", "junk"]))
    if spec == "range":
        axis = {
            "start": draw(SCALARS),
            "stop": draw(SCALARS),
            "num": draw(st.one_of(st.integers(-2, 50), SCALARS)),
            "scale": draw(st.sampled_from(["linear", "log", "cubic"])),
        }
    elif spec == "values":
        axis = {"values": draw(st.lists(SCALARS, max_size=5))}
    elif spec == "relative":
        axis = {
            "relative": draw(st.lists(MAGNITUDES, max_size=3)),
            "num": draw(st.integers(-1, 20)),
        }
    else:
        axis = draw(VALUES)
    if isinstance(axis, dict) and isinstance(axis.get("num"), int) and axis["num"] > 10**4:
        axis["num"] = 10**4
    return draw(
        st.sampled_from(
            [
                {key: axis},
                {"params": {key: axis}, "samples": draw(INTEGERS), "method": draw(TEXTS)},
                {"params": [key], "steps": draw(INTEGERS), "learning_rate": draw(MAGNITUDES)},
            ]
        )
    )


def _text(raw, raw_scalars) -> str:
    text = dumps(raw)
    for marker, scalar in raw_scalars.items():
        text = text.replace(marker, scalar)
    return text


@st.composite
def yaml_bytes(draw):
    """Whole-file mutations of a valid config's text: truncation, byte flips, encodings,
    duplicated lines, documents, aliases, deep nesting, binary data."""
    raw, scalars = draw(mutations())
    data = _text(raw, scalars).encode("utf-8", "surrogatepass")
    op = draw(
        st.sampled_from(
            [
                "plain",
                "truncate",
                "flip",
                "insert",
                "latin1",
                "utf16",
                "bom",
                "duplicate",
                "document",
                "alias",
                "bomb",
                "deep",
                "binary",
                "big",
            ]
        )
    )
    if op == "truncate" and data:
        data = data[: draw(st.integers(0, len(data)))]
    elif op == "flip" and data:
        i = draw(st.integers(0, len(data) - 1))
        data = data[:i] + bytes([draw(st.integers(0, 255))]) + data[i + 1 :]
    elif op == "insert":
        i = draw(st.integers(0, len(data)))
        data = data[:i] + draw(st.binary(max_size=8)) + data[i:]
    elif op == "latin1":
        data = b"description: caf\xe9\n" + data
    elif op == "utf16":
        data = data.decode("utf-8", "replace").encode("utf-16")
    elif op == "bom":
        data = b"\xef\xbb\xbf" + data
    elif op == "duplicate":
        lines = data.splitlines(keepends=True)
        if lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
        data = b"".join(lines)
    elif op == "document":
        data = data + b"\n---\nname: second\n"
    elif op == "alias":
        section = draw(st.sampled_from(["model", "gsa", "identify", "sweep", "nominal"]))
        data = b"plant: &p {m2: 1.5}\n" + section.encode() + b": *p\n" + data
    elif op == "bomb":
        section = draw(st.sampled_from(["gsa", "identify", "sweep", "description"]))
        lines = ["  a: &a [x, x, x, x, x, x, x, x, x]"] + [
            f"  {c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]"
            for p, c in zip("abcdefgh", "bcdefghi")
        ]
        data = f"{section}:\n".encode() + "\n".join(lines).encode() + b"\n"
    elif op == "deep":
        n = draw(st.integers(20, 5000))
        data = b"gsa: " + b"[" * n + b"]" * n + b"\n"
    elif op == "binary":
        data = draw(st.binary(min_size=1, max_size=64))
    elif op == "big":
        data = b"description: '" + b"a" * (1 << 20) + b"'\n"
    return data


# --- the CLI, in-process ------------------------------------------------------------------


def _cli(argv) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code
    return rc, err.getvalue()


def _assert_clean(rc, err, data):
    assert rc in (0, 2), (rc, err[-2000:], data[:500])
    assert "Traceback" not in err, (err[-3000:], data[:500])
    if rc == 2:
        assert err.startswith("fpijax: error: ") or "usage:" in err, err[:500]
        assert len(err) < MESSAGE_LIMIT, (len(err), err[:500])


def _check(data: bytes):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.yaml"
        path.write_bytes(data)
        before = sorted(os.listdir(tmp))
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            rc, err = _cli(["check", str(path)])
        finally:
            os.chdir(cwd)
        _assert_clean(rc, err, data)
        assert sorted(os.listdir(tmp)) == before  # check writes nothing
    return rc


def _run(data: bytes):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.yaml"
        path.write_bytes(data)
        out = Path(tmp) / "out"
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            rc, err = _cli(["run", str(path), "--out", str(out)])
        finally:
            os.chdir(cwd)
        _assert_clean(rc, err, data)
        if rc == 2:
            assert not out.exists(), (err[:500], sorted(p.name for p in out.iterdir()))
        else:
            assert (out / "summary.json").exists()
        assert sorted(os.listdir(tmp)) == sorted({"fuzz.yaml", *(["out"] if rc == 0 else [])})
    return rc


def _profile(examples, slow_examples):
    common = dict(
        deadline=None,
        database=None,
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
        ],
    )
    if SLOW:
        return settings(max_examples=slow_examples, **common)
    return settings(max_examples=examples, derandomize=True, **common)


SKIP_SLOW = pytest.mark.skipif(not SLOW, reason="the large fuzz profile: FPIJAX_SLOW_FUZZ=1")


# --- the fuzz tests -----------------------------------------------------------------------


@_profile(250, 3000)
@given(mutations())
def test_check_mutated_configs(case):
    _check(_text(*case).encode("utf-8", "surrogatepass"))


@_profile(150, 2000)
@given(yaml_bytes())
def test_check_mutated_yaml_files(data):
    _check(data)


@pytest.mark.slow  # test_check_mutated_configs is the unmarked fuzz.
@_profile(16, 150)
@given(mutations(run=True))
def test_run_mutated_configs_on_tiny_horizons(case):
    _run(_text(*case).encode("utf-8", "surrogatepass"))


@pytest.mark.slow
@SKIP_SLOW
@_profile(1, 100)
@given(yaml_bytes())
def test_run_mutated_yaml_files_slow(data):
    _run(data)


# --- fixed hostile inputs that the fuzz must keep covering ---------------------------------

HOSTILE = {
    "latin-1": b"name: caf\xe9\n",
    "binary": bytes(range(256)),
    "utf-16": "plant: {m2: 1.5}\n".encode("utf-16"),
    "recursive alias": b"gsa: &a {x: *a}\n",
    "deep nesting": b"gsa: " + b"[" * 20000 + b"]" * 20000 + b"\n",
    "5000-digit integer": b"plant: {m2: " + b"7" * 5000 + b"}\n",
    "alias bomb in gsa": (
        "gsa:\n  a: &a [x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"  {c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
            for p, c in zip("abcdefgh", "bcdefghi")
        )
    ).encode(),
    "duplicate key": b"plant:\n  m2: 1.5\n  m2: 2.0\n",
    "sexagesimal": b"simulation: {substeps: 1:30}\n",
    "leading-zero octal": b"simulation: {substeps: 010}\n",
    "denormal dt": b"simulation: {dt: 5e-324}\n",
    "t_end 1e308": b"simulation: {t_end: 1e308}\n",
    "terabytes of cycles": b"simulation: {dt: 1e-9, t_end: 100}\n",
    "nominal.shift 1e30": b"nominal: {shift: 1e30}\n",
    "plant.m2 1e308": b"plant: {m2: 1e308}\n",
    "controller.D 1e308": b"controller: {D: 1e308}\n",
    "controller.start 1e30": b"controller: {start: 1e30}\n",
    "huge echo": b"plant: {m3: '" + b"x" * 900_000 + b"'}\n",
    "t_skip past the last cycle": b"simulation: {t_end: 1.0, t_skip: 0.9995}\n",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_inputs_are_refused_without_hanging_with_a_short_message(name):
    import time

    start = time.perf_counter()
    assert _check(HOSTILE[name]) == 2, name
    # A hang bound, not a wall time (issue 19 item 6): an alias bomb or a 5000-digit integer
    # must be refused, not expanded or converted for minutes; a loaded 2-core machine may
    # take seconds for what takes milliseconds alone.
    assert time.perf_counter() - start < 60, name

"""config.yaml is written in the dialect it is read in: what is saved loads back equal.

PyYAML's own writer speaks YAML 1.1: it leaves '1e3', '0o17' or '1e-4' unquoted, which
the loader (YAML 1.2 core schema, fpijax/_yaml.py) reads back as numbers, so a saved
run's name '1e3' came back as '1000.0'. These tests write with the results writer and read
with the config loader, over strings chosen to be mistaken for something else.
"""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fpijax._yaml import loads
from fpijax.config._load import load_config
from fpijax.io._atomic import write_yaml

HOSTILE = [
    "1e3", "1e-4", "0o17", "0x1F", "010", "1_000", "1:30", ".5", "1.", "+1", "-0",
    ".inf", "-.inf", ".nan", "NaN", "inf", "null", "Null", "~", "", " ", "true", "False",
    "yes", "no", "on", "off", "y", "n", "2026-12-18", "!!python/object", "*alias", "&anchor",
    "- item", "key: value", "# comment", "'quoted'", '"double"', "a\nb", "tab\there",
    "trailing ", " leading", "ünïcødé", "=", "<<", "@at", "`tick", "%percent", "{a: 1}",
    "[1, 2]", "?", "|", ">", "0", "00", "1e400", "-1e-400",
]


def roundtrip(tmp_path, obj):
    path = tmp_path / "config.yaml"
    write_yaml(path, obj)
    return loads(path.read_text())


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_strings_come_back_as_the_same_strings(tmp_path, text):
    back = roundtrip(tmp_path, {"name": text, "description": [text], text or "k": text})
    assert back == {"name": text, "description": [text], text or "k": text}


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=20))
def test_any_string_comes_back_equal(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("yaml")
    assert roundtrip(tmp, {"description": text}) == {"description": text}


def test_numbers_bools_and_null_keep_their_types(tmp_path):
    obj = {"i": 7, "f": 1e-4, "big": 1e300, "neg": -0.5, "t": True, "z": None, "l": [1, 2.5]}
    back = roundtrip(tmp_path, obj)
    assert back == obj and type(back["i"]) is int and type(back["f"]) is float
    inf = roundtrip(tmp_path, {"x": math.inf})["x"]
    assert inf == math.inf


def test_a_saved_config_loads_back_with_its_name_and_description(tmp_path):
    config = load_config({"name": "1e3", "description": "0o17 at 1e-4"})
    path = tmp_path / "config.yaml"
    write_yaml(path, config.to_dict())
    again = load_config(path)
    assert (again.name, again.description) == ("1e3", "0o17 at 1e-4")
    assert again.to_dict() == config.to_dict()

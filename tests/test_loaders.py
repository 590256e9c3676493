"""One loader discipline for the files users hand in (issue 20): maps, agent cards, URDFs
(Optuna storages: tests/test_tune.py). Each is read once, bounded before parsing (bytes,
nesting, values), type-checked field by field; hypothesis fuzzes each schema, asserting a
ValueError naming the field, never another exception."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikgym.fitting import AugmentingMap
from ikgym.fitting.augmenting_map import SCHEMA
from ikgym.fitting.files import json_depth, parse_json

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**20, 10**20)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),  # (NaN and Infinity: refused while parsing, tested below)
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6),
                                                                        children, max_size=4),
    max_leaves=12)

VALID_MAP = {"schema": SCHEMA, "basis": {"name": "linear", "n": 3},
             "coefficients": [[0.1], [0.2], [0.3]], "meta": {}}
FUZZ = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(field=st.sampled_from(["schema", "basis", "coefficients", "meta", "basis.name",
                              "basis.n"]), value=json_values)
def test_map_loader_names_the_field_it_refuses(tmp_path, field, value):
    data = json.loads(json.dumps(VALID_MAP))
    if "." in field:
        outer, inner = field.split(".")
        data[outer][inner] = value
    else:
        data[field] = value
    path = tmp_path / "map.json"
    path.write_text(json.dumps(data))
    try:
        AugmentingMap.load(path)
    except ValueError as err:
        assert field.split(".")[0] in str(err) and "\n" not in str(err), str(err)


@FUZZ
@given(data=st.binary(max_size=200) | json_values.map(lambda v: json.dumps(v).encode()))
def test_map_loader_raises_only_value_error_on_any_bytes(tmp_path, data):
    path = tmp_path / "map.json"
    path.write_bytes(data)
    with pytest.raises(ValueError, match="map"):
        AugmentingMap.load(path)


@pytest.mark.parametrize("text, message", [
    (b"[" * 100_000 + b"]" * 100_000, "nested deeper than 32"),
    (b'{"coefficients": [NaN]}', "NaN, which is not JSON"),
    (b"[" + b"0," * (1 << 22) + b"0]", "more than"),
    (b'{"seed": -' + b"9" * 5000 + b"}", "the file holds an integer of 5001 digits"),
])
def test_json_is_bounded_before_and_while_parsing(text, message):
    with pytest.raises(ValueError, match=message):
        parse_json(text, "the file")


def test_json_depth_ignores_brackets_in_strings():
    assert json_depth(b'["[[[[", {"\\"{": 1}]') == 2


def test_a_fifo_map_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "fifo.json")
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not a regular file"):
        AugmentingMap.load(tmp_path / "fifo.json")
    assert time.perf_counter() - t0 < 2


def test_agent_card_checker_raises_only_value_error():
    from ikgym.benchmarks.rl.agents import check_card

    @FUZZ
    @given(card=st.dictionaries(st.sampled_from(["schema", "algo", "mode", "robot", "task",
                                                 "seed", "policy", "weights_sha256",
                                                 "eval_env_kwargs"]), json_values))
    def fuzz(card):
        try:
            check_card(card)
        except ValueError as err:
            assert "\n" not in str(err)

    fuzz()


# -- URDF: no DTD, no entities, bounded ---------------------------------------------------------
BOMB = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">
<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>
<robot name="&c;"><link name="base"/></robot>"""
EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="&secret;"><link name="base"/></robot>"""


@pytest.mark.parametrize("text", [BOMB, EXTERNAL])
def test_urdf_with_entities_is_refused_before_parsing(tmp_path, text):
    pytest.importorskip("pinocchio")
    from ikgym.robots.urdf import UrdfArm, without_geometry

    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(ValueError, match="DOCTYPE or entities"):
        UrdfArm(path, "base")
    with pytest.raises(ValueError, match="DOCTYPE or entities"):
        without_geometry(path)


def test_urdf_fifo_and_binary_are_one_line(tmp_path):
    pytest.importorskip("pinocchio")
    from ikgym.robots.urdf import UrdfArm

    os.mkfifo(tmp_path / "fifo.urdf")
    (tmp_path / "bin.urdf").write_bytes(bytes(range(256)) * 4)
    for name, message in (("fifo.urdf", "not a regular file"), ("bin.urdf", "not UTF-8")):
        with pytest.raises(ValueError, match=message):
            UrdfArm(tmp_path / name, "base")


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(alphabet="<>/=\" robotlinkjointname", max_size=120))
def test_urdf_loader_raises_only_value_error_on_junk(tmp_path, text):
    pytest.importorskip("pinocchio")
    from ikgym.robots.urdf import UrdfArm

    path = tmp_path / "junk.urdf"
    path.write_text(text)
    try:
        UrdfArm(path, "tool")
    except ValueError as err:
        assert "\n" not in str(err)


def test_the_shipped_map_still_loads(tmp_path):
    AugmentingMap.load(AugmentingMap(*_linear()).save(tmp_path / "ok.json"))


def _linear():
    from ikgym.fitting.bases import from_spec

    return from_spec({"name": "linear", "n": 3}), np.array([[0.1], [0.2], [0.3]])

"""Models from files, text and Python mappings; their numeric form; pickling.

* ``pwsys.load(path)``, ``pwsys.loads(text)`` and ``pwsys.build(mapping)`` of the
  same model give the same numeric arrays, names and fingerprint, and the same
  runs; a mapping is checked like a file (errors name the mapping);
* ``model.numeric(params)``: overrides as numbers or expressions of other
  parameters, dependent parameters follow, bad values are ``ParameterError``
  (unknown names with a suggestion, bounds with the declaration's line, cycles);
* ``model.pack(sets)`` of many sets equals ``numeric`` of each set, row by row,
  and reports each unusable set on its own; ``nm[k]`` is one set;
* a ``NumericModel`` and a ``CompiledModel`` (loaded, or built without a file)
  survive a pickle round trip and give identical results (simulate,
  steady_state, sweep).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import yaml
from helpers import MODELS, TESTS, load_model

import pwsys

ARRAYS = ("parameters", "M", "guards", "resets", "cond_rows", "signal_rows", "signal_quads",
          "input_rows", "omegas", "x0")


def same_arrays(a: pwsys.NumericModel, b: pwsys.NumericModel) -> None:
    assert len(a) == len(b)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("state_names", "output_names", "input_names", "mode_names",
                 "parameter_names"):
        assert getattr(a, name) == getattr(b, name), name


def same_runs(a: pwsys.Trajectory, b: pwsys.Trajectory) -> None:
    assert a.status == b.status
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.mode, b.mode)
    assert [(t.t, t.name) for t in a.transitions] == [(t.t, t.name) for t in b.transitions]


def same_orbits(a: pwsys.PeriodicOrbit, b: pwsys.PeriodicOrbit) -> None:
    assert (a.converged, a.periods, a.mode0, a.sequence) == (b.converged, b.periods, b.mode0,
                                                               b.sequence)
    np.testing.assert_array_equal(a.x0, b.x0)
    np.testing.assert_array_equal(a.floquet_multipliers, b.floquet_multipliers)
    assert {k: v.as_dict() for k, v in a.outputs.items()} == \
        {k: v.as_dict() for k, v in b.outputs.items()}


# ----------------------------------------------------------- file, text, mapping
@pytest.mark.parametrize("name", ["driveline", "bilinear", "clearance", "ferri_heck"])
def test_load_loads_and_build_agree(name: str) -> None:
    path = MODELS / f"{name}.yaml"
    text = path.read_text(encoding="utf-8")
    a, b = pwsys.load(path), pwsys.loads(text)
    c = pwsys.build(yaml.safe_load(text))
    assert a.file == str(path) and b.file == "<string>" and c.file == "<python>"
    assert a.fingerprint == b.fingerprint == c.fingerprint
    for other in (b, c):
        same_arrays(a.numeric(), other.numeric())
        assert other.parameter_names == a.parameter_names
        assert other.defaults == a.defaults
    same_runs(pwsys.simulate(a, 0.5, dt_out=0.01), pwsys.simulate(c, 0.5, dt_out=0.01))


def test_build_checks_a_mapping_like_a_file() -> None:
    data = yaml.safe_load((TESTS / "good_models" / "block.yaml").read_text())
    data["modes"]["stick"]["transitions"][0]["to"] = "slpi_pos"
    with pytest.raises(pwsys.ModelError) as exc:
        pwsys.build(data, "my_block")
    assert str(exc.value).startswith("my_block: ")
    assert "slpi_pos" in str(exc.value)
    with pytest.raises(pwsys.ModelError, match="a model is a mapping"):
        pwsys.build(["not", "a", "mapping"])
    with pytest.raises(pwsys.ModelError, match="unsupported value"):
        pwsys.build({**data, "description": object()})
    # numpy numbers are plain numbers in a mapping
    data = yaml.safe_load((TESTS / "good_models" / "block.yaml").read_text())
    data["parameters"]["F"] = np.float64(5.0)
    assert pwsys.build(data).defaults["F"] == 5.0


def test_fingerprint_follows_the_model_not_its_formatting() -> None:
    text = (MODELS / "driveline.yaml").read_text(encoding="utf-8")
    base = pwsys.loads(text).fingerprint
    assert pwsys.loads("# a comment\n" + text).fingerprint == base
    assert pwsys.loads(text.replace("value: 1010,", "value: 1011,")).fingerprint != base


# --------------------------------------------------------------------- parameters
def test_overrides_as_numbers_and_expressions() -> None:
    dl = load_model("driveline")
    p = dl.numeric({"I2": "0.1*I1", "f": 3}).parameter_values()
    assert p["I2"] == pytest.approx(0.02, rel=1e-15) and p["f"] == 3.0
    assert dl.parameters({"I2": "I1/4"})["I2"] == 0.05
    osc = load_model("tests/models/coulomb_oscillator.yaml")
    assert osc.defaults["w"] == pytest.approx(2 * math.pi * 1.2, rel=1e-15)
    nm = osc.numeric({"f": 2.0})
    assert nm.parameter_values()["w"] == pytest.approx(4 * math.pi, rel=1e-15)
    assert nm.forcing_period() == pytest.approx(0.5, rel=1e-15)  # w follows f


@pytest.mark.parametrize(("overrides", "match"), [
    ({"Tfs": 300.0}, r"unknown parameter 'Tfs' \(did you mean 'Tsf'"),
    ({"f": -1.0}, "parameter f = -1 must be > 0"),
    ({"C": -0.5}, "below its minimum 0"),
    ({"f": float("nan")}, "not finite"),
    ({"f": "1/0"}, "f"),
    ({"I1": "I2", "I2": "I1"}, "cycle"),
    ({"f": "__import__('os')"}, "f"),
])
def test_bad_parameters_are_refused(overrides: dict, match: str) -> None:
    with pytest.raises(pwsys.ParameterError, match=match):
        load_model("driveline").numeric(overrides)


def test_a_bound_error_names_the_declaration_line() -> None:
    with pytest.raises(pwsys.ParameterError) as exc:
        load_model("driveline").numeric({"K": 0.0})
    lines = (MODELS / "driveline.yaml").read_text().splitlines()
    assert lines[exc.value.line - 1].lstrip().startswith("K:")


def test_pack_equals_numeric_set_by_set() -> None:
    dl = load_model("driveline")
    sets = [{"f": 2.0}, {"f": -1.0}, {"f": 7.5, "Tsf": 300.0}, {"f": 31.0, "C": 2.0},
            {"I2": "0.3*I1"}]
    packed, errors = dl.pack(sets)
    assert len(packed) == len(sets)
    assert errors[1] == "parameter f = -1 must be > 0"
    assert [e is None for k, e in enumerate(errors) if k != 1] == [True] * 4
    for k, o in enumerate(sets):
        if k != 1:
            same_arrays(packed[k], dl.numeric(o))
            assert packed[k].parameter_values() == dl.numeric(o).parameter_values()


def test_a_flow_that_is_not_finite_is_an_error_of_its_set_only() -> None:
    text = (TESTS / "good_models" / "block.yaml").read_text()
    model = pwsys.loads(text.replace("m:  {value: 1.0, positive: true}",
                                     "m:  {value: 1.0, min: 0}"))
    packed, errors = model.pack([{"m": 1.0}, {"m": 0.0}, {"m": 2.0}])
    assert errors[0] is None and errors[2] is None
    assert "not finite" in errors[1]
    with pytest.raises(pwsys.ParameterError, match="not finite"):
        model.numeric({"m": 0.0})


def test_numeric_model_sets_and_names() -> None:
    dl = load_model("driveline")
    packed, _ = dl.pack([{"f": 2.0}, {"f": 3.0}, {"f": 4.0}])
    one = packed[1]
    assert len(one) == 1 and one.parameter_values()["f"] == 3.0
    assert packed[-1].parameter_values()["f"] == 4.0
    assert len(packed[0:2]) == 2
    with pytest.raises(IndexError):
        packed[3]
    assert one.mode_names == ("stick", "slip_pos", "slip_neg")
    assert one.state_names == ("delta1", "delta1_dot", "delta2", "delta2_dot")
    assert {"Tf", "Gamma", "energy"} <= set(one.output_names)
    assert one.mode_index("slip_neg") == 2 and one.mode_index(1) == 1
    with pytest.raises(KeyError, match="no mode 'glide'"):
        one.mode_index("glide")
    assert one.forcing_period() == pytest.approx(1 / 3, rel=1e-15)
    with pytest.raises(ValueError, match="one parameter set"):
        pwsys.simulate(packed, 1.0)
    with pytest.raises(pwsys.ParameterError, match="NumericModel"):
        pwsys.simulate(one, 1.0, params={"f": 5.0})
    with pytest.raises(pwsys.ParameterError):
        pwsys.sweep(one, "f", [1.0, 2.0])


def test_model_without_harmonic_input_has_no_forcing_period() -> None:
    from test_zeno import BALL

    with pytest.raises(pwsys.ParameterError, match="no harmonic input"):
        pwsys.steady_state(pwsys.loads(BALL))


def test_summary_names_the_model() -> None:
    text = load_model("driveline").summary()
    assert text.startswith("model driveline (")
    for word in ("stick", "slip_pos", "slip_neg", "Tsf=350", "delta1 [rad] (cyclic)"):
        assert word in text


# ------------------------------------------------------------------------- pickle
def test_numeric_model_pickles() -> None:
    nm = load_model("driveline").numeric({"f": 7.0})
    before = pwsys.simulate(nm, 1.0, dt_out=1e-3, sensitivity=True)  # fills nm's caches
    copy = pickle.loads(pickle.dumps(nm))
    assert copy.cache == {}
    same_arrays(nm, copy)
    after = pwsys.simulate(copy, 1.0, dt_out=1e-3, sensitivity=True)
    same_runs(before, after)
    np.testing.assert_array_equal(before.jacobian, after.jacobian)
    same_orbits(pwsys.steady_state(nm), pwsys.steady_state(copy))


@pytest.mark.parametrize("how", ["load", "build"])
def test_compiled_model_pickles(how: str) -> None:
    path = MODELS / "bilinear.yaml"
    model = pwsys.load(path) if how == "load" else \
        pwsys.build(yaml.safe_load(path.read_text()), "bilinear_in_python")
    copy = pickle.loads(pickle.dumps(model))
    assert copy.fingerprint == model.fingerprint and copy.file == model.file
    same_arrays(model.numeric({"f": 9.0}), copy.numeric({"f": 9.0}))
    same_runs(pwsys.simulate(model, 0.4, params={"f": 9.0}, dt_out=1e-3),
              pwsys.simulate(copy, 0.4, params={"f": 9.0}, dt_out=1e-3))
    same_orbits(pwsys.steady_state(model, params={"f": 9.0}),
                pwsys.steady_state(copy, params={"f": 9.0}))
    a = pwsys.sweep(model, "f", [6.0, 7.0, 8.0])
    b = pwsys.sweep(copy, "f", [6.0, 7.0, 8.0])
    assert a.as_dict() == b.as_dict()

"""Units, declared once in the model file, travel with every result: JSON documents carry
a ``units`` map, CSV headers ``name [unit]``, plots label their axes, ``check`` shows them.
Outputs declare theirs as ``name: {value: expression, unit: ...}``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import load_model, run_cli

import pwsys

OSCILLATOR = """
model: units_demo
parameters:
  k: {value: 4.0, unit: N/m}
  F: {value: 1.0, unit: N}
  w: {value: 1.0, unit: rad/s}
states:
  x: {unit: m}
  v: {unit: m/s}
inputs:
  u: {value: F*sin(w*t), unit: N}
flow: {x: v, v: u - k*x - 0.1*v}
outputs:
  spring: {value: k*x, unit: N, description: spring force}
  energy: {value: v**2/2 + k*x**2/2, unit: J}
  plain: x + v
modes:
  only: {terminal: true}
initial: {mode: only}
"""




def test_output_units_join_the_declared_ones() -> None:
    model = pwsys.loads(OSCILLATOR)
    units = model.numeric().structure.units
    assert units == {"k": "N/m", "F": "N", "w": "rad/s", "x": "m", "v": "m/s", "u": "N",
                     "spring": "N", "energy": "J"}  # "plain" declares none
    summary = model.summary()
    assert "x [m]" in summary and "spring [N]" in summary and "plain" in summary


def test_json_documents_carry_the_units(capsys, tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(OSCILLATOR)
    rc, _, err = run_cli(capsys, "simulate", path, "--t-end", "1", "--json", tmp_path / "r.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["units"]["spring"] == "N" and doc["units"]["x"] == "m"
    rc, _, err = run_cli(capsys, "steady", path, "--json", tmp_path / "o.json")
    assert rc == 0, err
    assert json.loads((tmp_path / "o.json").read_text())["units"]["energy"] == "J"
    rc, _, err = run_cli(capsys, "sweep", path, "--param", "w", "--range", "0.5", "1.5",
                         "--num", "3", "--outputs", "spring", "plain", "--csv",
                         tmp_path / "s.csv", "--json", tmp_path / "s.json")
    assert rc == 0, err
    header = (tmp_path / "s.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "w [rad/s]" and "spring_max [N]" in header and "plain_max" in header
    assert json.loads((tmp_path / "s.json").read_text())["units"]["w"] == "rad/s"
    result = pwsys.sweep(pwsys.loads(OSCILLATOR), "w", [1.0])
    assert result.units["spring"] == "N"
    assert pwsys.boundaries(load_model("driveline"), "f", 1, 20, num=20).units["f"] == "Hz"


@pytest.mark.parametrize(("entry", "words"), [
    ("{unit: N}", "value"),  # no expression
    ("{value: k*x, units: N}", "units"),  # a misspelt key
])
def test_a_bad_output_entry_is_refused_with_its_line(entry: str, words: str) -> None:
    text = OSCILLATOR.replace("spring: {value: k*x, unit: N, description: spring force}",
                              f"spring: {entry}")
    with pytest.raises(pwsys.ModelError) as info:
        pwsys.loads(text, file="m.yaml")
    message = str(info.value)
    assert "m.yaml:" in message and words in message, message


def test_recordings_carry_the_units(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from pwsys.outputs.rerun_sink import RerunRecorder

    path = tmp_path / "u.rrd"
    with RerunRecorder(path) as rec:
        pwsys.simulate(load_model("driveline"), 0.05, observer=rec)
    static = {c.entity_path: c.to_record_batch() for c in RrdReader(path).stream().to_chunks()
              if c.is_static}
    assert static["/states/delta2"].column("SeriesLines:names").to_pylist() == [
        ["delta2 [rad]"]]  # the plot's legend
    units = static["/__properties/model"].column("units").to_pylist()[0]
    assert "Tf=N m" in units and "f=Hz" in units


def test_plots_in_the_paper_style_leave_matplotlib_alone(tmp_path: Path) -> None:
    """The command line's figures: 200 dpi, axes labelled with units, drawn without
    touching matplotlib's global settings (a user's own figures keep theirs)."""
    import matplotlib as mpl
    from matplotlib.image import imread

    from pwsys.outputs.plots import plot_boundaries, plot_sweep

    before = dict(mpl.rcParams)
    model = load_model("clearance")
    sweep = pwsys.sweep(model, "omega", [0.5, 0.6, 0.7])
    plot_sweep([sweep], ["x"], str(tmp_path / "s.png"))
    plot_boundaries([pwsys.boundaries(model, "omega", 0.3, 2.0, num=40)],
                    str(tmp_path / "b.png"))
    assert dict(mpl.rcParams) == before
    assert imread(tmp_path / "s.png").shape[1] == round(5.2 * 2 * 200)  # 200 dpi

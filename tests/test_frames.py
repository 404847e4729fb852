"""Results as pandas data frames: the same numbers as the result objects, the units in
``attrs["units"]``, and a clear error where pandas is missing."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_model

import pwsys

pd = pytest.importorskip("pandas")


def test_a_run_as_a_frame() -> None:
    model = load_model("driveline")
    run = pwsys.simulate(model, 0.5, params={"f": 7.0}, dt_out=1e-3)
    df = run.to_pandas()
    assert df.index.name == "t" and len(df) == len(run.t)
    np.testing.assert_array_equal(df.index.to_numpy(), run.t)
    np.testing.assert_array_equal(df["delta2"].to_numpy(), run["delta2"])
    np.testing.assert_array_equal(df["Tf"].to_numpy(), run["Tf"])
    assert list(df["mode"][:1]) == ["stick"] and set(df["mode"]) <= set(run.mode_names)
    assert df.attrs["units"]["delta2"] == "rad" and df.attrs["units"]["Tf"] == "N m"
    ds = run.to_xarray()
    assert ds.sizes["t"] == len(run.t) and ds["delta2"].attrs["units"] == "rad"
    np.testing.assert_array_equal(ds["delta2"].values, run["delta2"])
    assert ds["t"].attrs["units"] == "s"


def test_sweeps_orbits_branches_and_maps_as_frames() -> None:
    model = load_model("driveline")
    sweep = pwsys.sweep(model, "f", [6.0, 7.0, 8.0])
    df = sweep.to_pandas()
    assert df.index.name == "f" and list(df.index) == [6.0, 7.0, 8.0]
    assert df["converged"].all()
    assert list(df["delta2_max"]) == list(sweep.metric("delta2", "max"))
    assert list(df["period"]) == [p.period for p in sweep.points]
    assert df.attrs["units"]["f"] == "Hz" and df.attrs["model"] == "driveline"
    ds = sweep.to_xarray()
    assert list(ds["f"].values) == [6.0, 7.0, 8.0] and ds["f"].attrs["units"] == "Hz"
    assert ds["delta2_max"].attrs["units"] == "rad" and ds.attrs["model"] == "driveline"
    np.testing.assert_array_equal(ds["Tf_rms"].values, sweep.metric("Tf", "rms"))
    orbit = pwsys.steady_state(model, params={"f": 7.0})
    table = orbit.to_pandas()
    assert table.loc["delta2", "max"] == orbit.outputs["delta2"].max
    assert table.loc["Tf", "rms"] == orbit.outputs["Tf"].rms
    branch = pwsys.continuation(model, "f", 6.0, 6.4, max_points=5)
    rows = branch.to_pandas()
    assert len(rows) == sum(len(b.points) for b in branch.branches)
    assert rows["f"].between(6.0, 6.4).all()
    grid = pwsys.regimes(model, "f", [6.0, 16.0], "Tsf", [300.0, 400.0]).to_pandas()
    assert len(grid) == 4 and set(grid["Tsf"]) == {300.0, 400.0}
    assert set(grid.loc[grid["f"] == 16.0, "label"]) == {"stick only"}


def test_without_pandas_the_error_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    run = pwsys.simulate(load_model("clearance"), 0.1)
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if it were not installed
    with pytest.raises(pwsys.PwsysError, match=r"pip install 'pwsys\[pandas\]'"):
        run.to_pandas()


def test_notebooks_show_a_summary_table() -> None:
    model = load_model("driveline")
    sweep = pwsys.sweep(model, "f", np.linspace(5.0, 9.0, 12))
    html = sweep._repr_html_()
    assert html.count("<tr>") == 1 + 10 and "and 2 more" in html and "SweepResult(" in html
    branch = pwsys.continuation(model, "f", 1.5, 2.5, max_points=40)
    html = branch._repr_html_()
    assert "grazing" in html and "<table>" in html

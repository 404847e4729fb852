"""Recordings read back through rerun's own API equal what the engine computed.

Every check reads the saved ``.rrd`` with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41;
``rr.dataframe`` was removed in 0.29) and pyarrow, and compares with the
``Trajectory``: the transitions (count, exact times, ``from``/``to``), the
``delta2`` series, the mode track; the 20 s, 7 Hz driveline file also passes the
viewer binary's own loader (``rerun rrd verify``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from helpers import MODELS, load_model

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

import pwsys  # noqa: E402
from pwsys.outputs.rerun_sink import (  # noqa: E402
    RerunRecorder,
    ViewerError,
    record_orbit,
    record_sweep,
    replay,
    verify_rrd,
    viewer_binary,
)

MODEL_FILE = MODELS / "driveline.yaml"
DRIVELINE = load_model("driveline")


def chunks(path: Path, entity: str, *, static: bool = False) -> list[pa.RecordBatch]:
    return [c.to_record_batch() for c in RrdReader(path).stream().to_chunks()
            if c.entity_path == entity and c.is_static == static]


def column(path: Path, entity: str, name: str, *, order: str | None = None) -> list:
    """One column of an entity over all its (non-static) chunks, sorted by ``order``."""
    batches = chunks(path, entity)
    assert batches, f"no data for {entity}"
    values = [v for b in batches for v in b.column(name).to_pylist()]
    if order is None:
        return values
    keys = [k for b in batches for k in _ints(b.column(order))]
    return [v for _, v in sorted(zip(keys, values, strict=True), key=lambda kv: kv[0])]


def _ints(col: pa.Array) -> list[int]:
    if pa.types.is_duration(col.type):
        col = col.cast(pa.int64())
    return col.to_pylist()


def ns(path: Path, entity: str, *, order: str | None = None,
       timeline: str = "sim_time") -> np.ndarray:
    """A duration timeline's integer nanoseconds for an entity's rows."""
    batches = chunks(path, entity)
    vals = [k for b in batches for k in _ints(b.column(timeline))]
    if order is not None:
        keys = [k for b in batches for k in _ints(b.column(order))]
        vals = [v for _, v in sorted(zip(keys, vals, strict=True))]
    return np.array(vals, dtype=np.int64)


def scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time ns, values) of a single-series Scalars entity, in time order."""
    t = ns(path, entity)
    v = np.array([x[0] for x in column(path, entity, "Scalars:scalars")])
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


@pytest.fixture(scope="module")
def run_20s(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, pwsys.Trajectory]:
    path = tmp_path_factory.mktemp("rrd") / "driveline_f7.rrd"
    rec = RerunRecorder(path, application_id="pwsys_test", parameters={"f": 7})
    traj = pwsys.simulate(DRIVELINE, 20, params={"f": 7}, dt_out=1e-3, observer=rec)
    assert rec.closed  # on_end finalised the file
    assert traj.completed and len(traj.transitions) > 100
    return path, traj


def test_transitions_equal_the_trajectory(run_20s) -> None:
    path, traj = run_20s
    trs = traj.transitions
    t_exact = np.array(column(path, "/events", "t", order="event")).ravel()
    assert len(t_exact) == len(trs)
    np.testing.assert_array_equal(t_exact, traj.event_times)  # exact floats, bit for bit
    t_ns = ns(path, "/events", order="event")
    assert np.max(np.abs(t_ns - traj.event_times * 1e9)) <= 1.0
    assert [v[0] for v in column(path, "/events", "source", order="event")] == \
        [tr.source for tr in trs]
    assert [v[0] for v in column(path, "/events", "target", order="event")] == \
        [tr.target for tr in trs]
    assert sorted(_ints(pa.chunked_array([b.column("event") for b in chunks(path, "/events")]))
                  ) == list(range(1, len(trs) + 1))
    guards = column(path, "/events", "guard", order="event")
    conds = column(path, "/events", "condition_value", order="event")
    before = column(path, "/events", "state_before.delta2", order="event")
    for tr, g, c, b in zip(trs, guards, conds, before, strict=True):
        assert g == [tr.guard] and c == [tr.condition_value] and b == [tr.state_before[2]]
    texts = column(path, "/transitions", "TextLog:text", order="event")
    assert len(texts) == len(trs)
    for tr, text in zip(trs, texts, strict=True):
        assert f"{tr.source} → {tr.target}" in text[0] and repr(tr.guard) in text[0]
        assert f"t={tr.t:.12g} s" in text[0]


def test_delta2_and_other_series_equal_the_samples(run_20s) -> None:
    path, traj = run_20s
    t, delta2 = scalars(path, "/states/delta2")
    np.testing.assert_array_equal(t, np.rint(traj.t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(delta2, traj["delta2"])
    _, tf = scalars(path, "/outputs/Tf")
    np.testing.assert_array_equal(tf, traj["Tf"])  # the friction torque
    _, te = scalars(path, "/inputs/Te")  # the engine torque, as an input
    np.testing.assert_allclose(te, traj["Te"], rtol=1e-12, atol=1e-9)
    # Transition markers on the delta2 plot sit on the curve at the event times.
    t_ev, d_ev = scalars(path, "/states/delta2/events")
    assert len(t_ev) == len(traj.transitions)
    np.testing.assert_array_equal(d_ev, [tr.state_before[2] for tr in traj.transitions])


def test_mode_track_matches(run_20s) -> None:
    path, traj = run_20s
    states = [v[0] for v in column(path, "/mode", "StateChange:state", order="event")]
    assert states == [DRIVELINE.mode_names[0]] + \
        [tr.target for tr in traj.transitions]
    # The mode in force at every sample (latest change at or before it) is the sample's mode.
    change_t = np.concatenate([[0.0], traj.event_times])
    k = np.searchsorted(change_t, traj.t, side="right") - 1
    assert [states[i] for i in k] == traj.mode_name_at_samples()
    config = chunks(path, "/mode", static=True)
    assert config[0].column("StateConfiguration:values").to_pylist() == \
        [list(traj.mode_names)]
    assert len(config[0].column("StateConfiguration:colors").to_pylist()[0]) == \
        len(traj.mode_names)


def blueprint_views(path: Path) -> tuple[dict[str, dict], dict[str, dict]]:
    """The recording's one blueprint: its views and containers by entity path, each a
    dict of the stored components (``display_name``, ``query``, ``view_range``, ...)."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    parts: dict[str, dict] = {}
    for c in reader.stream(store=bp).to_chunks():
        b = c.to_record_batch()
        for name in b.schema.names:
            if ":" in name:
                field = name.split(":", 1)[1]
                value = b.column(name).to_pylist()[0]
                if field not in ("query", "contents"):  # lists by nature
                    value = value[0] if isinstance(value, list) and len(value) == 1 else value
                owner = "/".join(c.entity_path.split("/")[:3])
                parts.setdefault(owner, {})[field] = value
    views = {k: v for k, v in parts.items() if k.startswith("/view/")}
    containers = {k: v for k, v in parts.items() if k.startswith("/container/")}
    return views, containers


def test_file_metadata_blueprint_and_no_wall_clock(run_20s) -> None:
    path, traj = run_20s
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ["pwsys_test"]
    params = chunks(path, "/__properties/parameters", static=True)[0]
    assert params.column("f").to_pylist() == [[7.0]]
    summary = reader.store().summary()
    assert "log_time" not in summary and "log_tick" not in summary  # deterministic content
    views, containers = blueprint_views(path)
    by_name = {v["display_name"]: v for v in views.values()}
    assert len(by_name) == len(views)  # no two panels of one title
    # The overview, top to bottom: the stick test, the slip speed, delta2, the mode track,
    # the transition log and the exact events.
    overview = next(c for c in containers.values() if c.get("display_name") == "overview")
    order = [views["/" + x]["display_name"] for x in overview["contents"]
             if x.startswith("view/")]
    assert order == ["Tf and Gamma against ±Tsf [N m]", "delta1_dot [rad/s]", "delta2 [rad]",
                     "mode"]
    stick = by_name["Tf and Gamma against ±Tsf [N m]"]
    assert stick["class_identifier"] == "TimeSeries"
    assert stick["query"] == ["/outputs/Tf", "/outputs/Gamma", "/levels/Gamma"]
    assert by_name["delta2 [rad]"]["query"] == ["/states/delta2/**"]  # with its markers
    assert by_name["mode"]["class_identifier"] == "StateTimeline"
    assert by_name["transitions"]["class_identifier"] == "TextLog"
    assert by_name["events (exact)"]["class_identifier"] == "Dataframe"
    # Every axis of the overview spans the run and a strip for the legends (RightTop).
    end = int(round(traj.final_time * 1.2e9))
    for name in order:
        assert by_name[name]["view_range"] == {"start": 0, "end": end}, name
        assert by_name[name]["titlebar"] is False, name
    for name in order[:3]:
        assert by_name[name]["visible"] is True and by_name[name]["corner"] == 2, name
    # Everything else, in the second tab, with unique titles and no legend over the data.
    rest = {"delta1 [rad]", "delta2_dot [rad/s]", "Te (output) [N m]", "energy [J]",
            "power_in [W]", "power_loss [W]", "Te (input) [N m]", "TD (constant) [N m]",
            "Lmom [N m s]"}
    assert set(by_name) == set(order) | {"transitions", "events (exact)"} | rest
    for name in rest:
        assert by_name[name]["visible"] is False, name
    tabs = next(c for c in containers.values() if "active_tab" in c)
    assert containers["/" + tabs["active_tab"]] is overview
    assert {c.get("display_name") for c in containers.values()} >= {"overview", "more signals"}
    # The guard levels of Gamma: +-Tsf over the whole run.
    levels = chunks(path, "/levels/Gamma")
    values = {tuple(v) for b in levels for v in b.column("Scalars:scalars").to_pylist()}
    assert values == {(350.0, -350.0)}
    t = ns(path, "/levels/Gamma")
    assert t.min() == 0 and t.max() == int(round(traj.final_time * 1e9))
    names = chunks(path, "/levels/Gamma", static=True)[0].column("SeriesLines:names")
    assert names.to_pylist() == [["±Tsf = ±350 N m"] * 2]


@pytest.mark.subprocess
def test_viewer_binary_verifies_the_20s_recording(run_20s) -> None:
    path, _ = run_20s
    binary = viewer_binary()
    assert Path(binary).is_file()
    proc = subprocess.run([binary, "rrd", "verify", str(path)], capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "verified without error" in proc.stdout + proc.stderr
    ok, _ = verify_rrd(path)
    assert ok


@pytest.mark.subprocess
def test_verify_rejects_a_broken_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"RRF2 this is not a recording")
    ok, out = verify_rrd(bad)
    assert not ok, out


def test_record_orbit(tmp_path: Path) -> None:
    orbit = pwsys.steady_state(DRIVELINE, params={"f": 7})
    assert orbit.converged
    path = tmp_path / "orbit.rrd"
    traj = record_orbit(orbit, DRIVELINE, path, samples=500)
    t, delta2 = scalars(path, "/states/delta2")
    assert len(t) == 501
    np.testing.assert_array_equal(delta2, traj["delta2"])
    assert [v[0] for v in column(path, "/events", "target", order="event")] == \
        [tr.target for tr in orbit.transitions]
    np.testing.assert_allclose(np.ravel(column(path, "/events", "t", order="event")),
                               [tr.t for tr in orbit.transitions], rtol=0, atol=1e-9)
    info = chunks(path, "/orbit", static=True)[0]
    assert info.column("period").to_pylist() == [[orbit.period]]
    assert info.column("delta2.max").to_pylist() == [[orbit.outputs["delta2"].max]]
    assert chunks(path, "/__properties/orbit", static=True)
    assert verify_rrd(path)[0]


def test_record_sweep(tmp_path: Path) -> None:
    values = np.linspace(5.0, 10.0, 4)
    res = pwsys.sweep(DRIVELINE, "f", values)
    path = tmp_path / "sweep.rrd"
    record_sweep([res], DRIVELINE, path, outputs=["delta2", "Tf"], samples=200)
    exact = np.ravel(column(path, "/sweep/points", "value", order="f_index"))
    np.testing.assert_array_equal(exact, values)
    f_ns = ns(path, "/sweep/response/delta2/max", order="f_index", timeline="f")
    np.testing.assert_array_equal(f_ns, np.rint(values * 1e9).astype(np.int64))
    resp = np.ravel(column(path, "/sweep/response/delta2/max", "Scalars:scalars",
                           order="f_index"))
    np.testing.assert_array_equal(resp, res.metric("delta2", "max"))
    entities = {c.entity_path for c in RrdReader(path).stream().to_chunks()}
    for v, p in zip(values, res.points, strict=True):
        if p.converged:
            base = "/sweep/" + rr.escape_entity_path_part(f"f={v:.4g}")
            assert {f"{base}/states/delta2", f"{base}/outputs/Tf", f"{base}/mode"} <= entities
            assert f"{base}/states/delta1" not in entities  # only the requested outputs
    assert RrdReader(path).blueprints()
    assert verify_rrd(path)[0]


def test_runs_share_one_recording_and_exceptions_still_finalise(tmp_path: Path) -> None:
    path = tmp_path / "two.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        with RerunRecorder(path, close_on_end=False) as rec:
            for f in (5.0, 9.0):
                pwsys.simulate(DRIVELINE, 0.5, params={"f": f}, dt_out=1e-2,
                               observer=rec.child(f"/runs/f={f:g}"))
            raise RuntimeError("boom")
    entities = {c.entity_path for c in RrdReader(path).stream().to_chunks()}
    assert {"/runs/f\\=5/states/delta2", "/runs/f\\=9/states/delta2"} <= entities
    assert verify_rrd(path)[0]


@pytest.mark.subprocess
def test_replay_serves_the_web_viewer_without_a_display(tmp_path: Path) -> None:
    """``pwsys replay FILE --web``: no display needed; the web viewer answers over HTTP on
    the port asked for (and the no-display message points to it)."""
    import signal
    import socket
    import time
    import urllib.request

    path = tmp_path / "r.rrd"
    with RerunRecorder(path) as rec:
        pwsys.simulate(DRIVELINE, 0.1, observer=rec)
    with socket.socket() as sock:  # a free port
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen([sys.executable, "-P", "-m", "pwsys", "replay", str(path), "--web",
                             "--port", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        status, end = None, time.monotonic() + 60
        while status is None and time.monotonic() < end and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    status = r.status
            except OSError:
                time.sleep(0.2)
        assert status == 200, proc.poll()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # pwsys and the viewer it started
        proc.wait()
    assert f"http://localhost:{port}" in proc.stderr.read().decode()


def test_spawn_and_replay_without_a_display(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    if sys.platform.startswith(("win", "darwin")):
        pytest.skip("a window server is always there")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerError, match="no display.*DISPLAY.*WAYLAND_DISPLAY"):
        RerunRecorder(spawn=True)
    with pytest.raises(ViewerError, match="no display"):
        RerunRecorder(tmp_path / "x.rrd", spawn=True)
    assert not (tmp_path / "x.rrd").exists()  # nothing half-written
    path = tmp_path / "r.rrd"
    with RerunRecorder(path) as rec:
        pwsys.simulate(DRIVELINE, 0.1, observer=rec)
    with pytest.raises(ViewerError, match="cannot replay .*no display.*replay FILE.rrd --web"):
        replay(path)
    with pytest.raises(ViewerError, match="no such file"):
        replay(tmp_path / "missing.rrd")
    with pytest.raises(ValueError, match="path, spawn=True, or a stream"):
        RerunRecorder()


@pytest.mark.subprocess
def test_engine_never_imports_rerun() -> None:
    code = ("import sys, pwsys, pwsys.core, pwsys.analysis.sweep, pwsys.analysis.steady, "
            "pwsys.outputs.export, pwsys.outputs.progress\n"
            "m = pwsys.load(sys.argv[1])\n"
            "pwsys.simulate(m, 0.1); pwsys.steady_state(m); pwsys.sweep(m, 'f', [6.0, 7.0])\n"
            "assert 'rerun' not in sys.modules, 'rerun imported'")
    # -P: the installed package, not the checkout in the current directory.
    subprocess.run([sys.executable, "-P", "-c", code, str(MODEL_FILE)], check=True,
                   timeout=120)


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.skipif(not sys.platform.startswith("linux") or "DISPLAY" in os.environ
                    or "WAYLAND_DISPLAY" in os.environ,
                    reason="needs a Linux machine without a display")
def test_spawn_with_an_unreachable_display_still_writes_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The viewer binary really starts and fails on the X server: the run must neither hang
    # nor lose the file.
    monkeypatch.setenv("DISPLAY", ":97")
    path = tmp_path / "spawned.rrd"
    with pytest.warns(RuntimeWarning, match="viewer did not start"):
        rec = RerunRecorder(path, spawn=True, spawn_port=9977)
    pwsys.simulate(DRIVELINE, 0.2, dt_out=1e-3, observer=rec)
    assert rec.closed and verify_rrd(path)[0]


def test_a_composed_model_records_a_mode_track_per_element(tmp_path: Path) -> None:
    """CoupledClutches: besides the combination's track, each clutch and schedule has its
    own, equal to the run's element modes at every transition, and the default layout
    shows them under the combination's."""
    path = tmp_path / "coupled.rrd"
    rec = RerunRecorder(path, application_id="pwsys_test")
    traj = pwsys.simulate(load_model("coupled_clutches"), 1.5, observer=rec)
    assert rec.closed and traj.completed
    regions = dict(load_model("coupled_clutches").numeric().structure.regions)
    names = list(load_model("coupled_clutches").mode_names)
    combos = [names[0]] + [tr.target for tr in traj.transitions]  # names[0]: the initial
    for el in ("clutch1", "clutch2", "clutch3", "step2", "step3"):
        states = [v[0] for v in column(path, f"/modes/{el}", "StateChange:state",
                                       order="event")]
        assert states == [regions[el][names.index(c)] for c in combos], el
        config = chunks(path, f"/modes/{el}", static=True)
        assert set(config[0].column("StateConfiguration:values").to_pylist()[0]) == set(
            regions[el])
    assert states[-1] == "phase1" and [v[0] for v in column(
        path, "/modes/clutch1", "StateChange:state", order="event")][-1] == "free"
    views, _ = blueprint_views(path)
    assert any(v.get("display_name") == "element modes" for v in views.values())

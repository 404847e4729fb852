"""The work items of the benchmark, each timed for every approach in this process.

(a) one steady state at 7 Hz; (b) the sweep f = linspace(1, 40, 200), for the
hand-written approaches on every 10th value; (c) pwsys's scaling with points
and workers; (d) d2 max of each approach against pwsys's exact value, and the
PASS/FAIL check of :mod:`.accuracy`; (e) the run of the README's first command
(``pwsys simulate models/driveline.yaml -p f=7 --t-end 20 --dt-out 0.001``) as
:func:`pwsys.simulate` in this process. Results are plain dicts (the JSON report).

pwsys has one exact engine (the compiled numba kernel); its rows keep the key
``pwsys_compiled``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pwsys
from pwsys import PeriodicOrbit, SweepResult

from . import accuracy, plain, smoothed
from .timing import Timing, progress, timed

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "driveline.yaml"
SMOOTH_MODEL = ROOT / "models" / "driveline_smooth.yaml"
SIGMA = 100.0
README_RUN = {"f": 7.0, "t_end": 20.0, "dt_out": 1e-3}  # the README's first command


@dataclass(frozen=True)
class Settings:
    """How much of each work item is run (full run vs ``--quick``)."""

    quick: bool = False
    repeat: int = 5  # timed runs per row of (a) and (b)
    # The pwsys rows take tens of ms: one pause of this shared machine or one full
    # garbage collection (~0.1 s with a sympy-sized heap) is a large share of a run, so
    # they take more runs for a median that says what a run costs.
    fast_repeat: int = 15
    f: float = 7.0
    num: int = 200  # sweep points (b)
    stride: int = 10  # the hand-written approaches run every stride-th sweep value
    scaling_points: tuple[int, ...] = (50, 200, 500, 1000, 2000)
    workers: tuple[int, ...] = (1, 2)
    scaling_repeat: int = 3
    scaling_budget: float = 15.0  # seconds of timed runs per scaling cell
    rk45_periods: int = 3  # RK45 periods timed for the per-period cost (0: no RK45 rows)
    rk45_stick: bool = True  # also time RK45 in the stick regime (else: the 7 Hz cost)
    full_rk45: bool = False  # also run the whole RK45 steady state at 7 Hz once
    pwsys_smooth: bool = True  # time pwsys's own smooth path (driveline_smooth.yaml, LSODA)
    compile_timing: bool = True  # cold / warm start of the kernel (subprocesses)
    deadline: float = 200.0  # scaling cells are skipped once the run is this many seconds old


FULL = Settings()
QUICK = Settings(quick=True, repeat=1, fast_repeat=1, num=20, stride=10, scaling_points=(20,),
                 scaling_repeat=1, scaling_budget=1.0, rk45_periods=0, rk45_stick=False,
                 workers=(1,),
                 pwsys_smooth=False, compile_timing=False, deadline=30.0)


class Bench:
    """Shared state of one benchmark run: the models, the clock, the exact references."""

    def __init__(self, settings: Settings) -> None:
        self.s = settings
        self.start = time.perf_counter()
        self.cm = pwsys.load(MODEL)
        names = [f.name for f in dataclasses.fields(plain.Driveline)]
        self.params = {k: v for k, v in self.cm.defaults.items() if k in names}
        # The hand-written models use this state order; the comparison relies on it.
        if tuple(self.cm.state_names) != ("delta1", "delta1_dot", "delta2", "delta2_dot"):
            raise RuntimeError(f"{MODEL}: unexpected states {self.cm.state_names}")

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def driveline(self, f: float) -> plain.Driveline:
        """The hand-written model with the parameters of models/driveline.yaml."""
        return plain.Driveline(**{**self.params, "f": float(f)})

    def pwsys_steady(self, f: float) -> PeriodicOrbit:
        return pwsys.steady_state(self.cm, params={"f": float(f)})

    def pwsys_sweep(self, values: np.ndarray, workers: int = 1) -> SweepResult:
        return pwsys.sweep(self.cm, "f", values, workers=workers)


def row(approach: str, key: str, timing: Timing | None, *, note: str = "",
        estimated: bool = False, **extra: Any) -> dict[str, Any]:
    """One table row; ``timing`` None means not run (``note`` says why)."""
    return {"approach": approach, "key": key, "available": timing is not None,
            "estimated": estimated, "note": note,
            "timing": timing.as_dict() if timing is not None else None, **extra}


# (a) --------------------------------------------------------------------------------------

def single(b: Bench) -> dict[str, Any]:
    """One steady state at ``f``: every approach, median of ``repeat`` runs."""
    s, f = b.s, b.s.f
    rows = []
    progress(f"(a) steady state at {f:g} Hz: pwsys")
    t_c, orbit = timed(lambda: b.pwsys_steady(f), s.fast_repeat)
    exact = orbit.outputs["delta2"].max
    rows.append(row("pwsys steady_state (compiled kernel)", "pwsys_compiled", t_c,
                    d2_max=exact, note="after one warm-up call (compile time: see below)"))
    progress("(a) plain solve_ivp RK45 + events")
    p = b.driveline(f)
    # (the hand-written approaches compile nothing: no untimed warm-up run)
    t_pl, res = timed(lambda: plain.steady_state(p), s.repeat, warmup=False)
    rows.append(row("plain: solve_ivp RK45 + events, restarts", "plain", t_pl,
                    d2_max=res.d2_max, periods=res.periods, converged=res.converged,
                    x_active_norm=float(np.linalg.norm(res.x0[plain.ACTIVE])),
                    note=f"{res.periods} periods from rest, "
                         f"{res.solve_ivp_calls} solve_ivp calls"))
    progress("(a) smoothed model, hand-written solve_ivp LSODA")
    t_ls, sres = timed(lambda: smoothed.steady_state(p, "LSODA", SIGMA), s.repeat,
                       warmup=False)
    rows.append(row("smoothed tanh: solve_ivp LSODA (hand-written)", "smooth_lsoda", t_ls,
                    d2_max=sres.d2_max, periods=sres.periods, converged=sres.converged,
                    note=f"{sres.periods} periods from rest, analytic Jacobian"))
    if s.rk45_periods:  # (not with --quick: one stiff RK45 period takes seconds)
        rows.append(_rk45_single(b, p, sres))
    if s.pwsys_smooth:
        progress("(a) pwsys smooth path (driveline_smooth.yaml, LSODA)")
        sm = pwsys.load(SMOOTH_MODEL)

        def run_smooth() -> PeriodicOrbit:
            return pwsys.steady_state(sm, params={"f": f, "sigma": SIGMA}, method="LSODA")

        t_ps, ops = timed(run_smooth, s.repeat, warmup=False)
        rows.append(row("smoothed tanh: pwsys steady_state, LSODA", "pwsys_smooth_lsoda", t_ps,
                        d2_max=ops.outputs["delta2"].max,
                        note="Newton shooting, FD Jacobian, period map at rtol 1e-10"))
    return {"f": f, "exact_d2_max": exact, "rows": rows, "orbit": _orbit_info(orbit),
            "smooth_x0": sres.x0.tolist(), "smooth_periods": sres.periods}


def _rk45_single(b: Bench, p: plain.Driveline, sres: smoothed.SmoothResult) -> dict[str, Any]:
    """RK45 on the smoothed model: per-period cost times the periods the criterion needs.

    A whole RK45 steady state takes about a minute at 7 Hz (the tanh makes it
    stiff), so by default one period is timed from the converged LSODA state and
    multiplied by the periods the same criterion needed with LSODA (same equations,
    same contraction) plus the final period that measures d2 max.
    """
    progress(f"(a) smoothed model, solve_ivp RK45: {b.s.rk45_periods} period(s)")
    times, _, d2 = smoothed.period_cost(p, "RK45", sres.x0, SIGMA, repeat=b.s.rk45_periods)
    per = Timing(times)
    n_periods = sres.periods + 1
    extra = {"d2_max": d2, "per_period": per.as_dict(), "periods": n_periods,
             "per_sim_second": per.median * p.f}
    if b.s.full_rk45:
        progress("(a) smoothed model, solve_ivp RK45: the whole steady state (--full-rk45)")
        t = time.perf_counter()
        full = smoothed.steady_state(p, "RK45", SIGMA)
        dt = time.perf_counter() - t
        return row("smoothed tanh: solve_ivp RK45 (hand-written)", "smooth_rk45", Timing([dt]),
                   note=f"run once, {full.periods} periods from rest", **{
                       **extra, "d2_max": full.d2_max, "periods": full.periods})
    return row("smoothed tanh: solve_ivp RK45 (hand-written)", "smooth_rk45",
               per.scaled(n_periods), estimated=True,
               note=f"est. {n_periods} periods x {per.n} timed period(s) "
                    f"of {per.median:.2f} s (stiff)", **extra)


def _orbit_info(orbit: PeriodicOrbit) -> dict[str, Any]:
    return {"rho": _rho(orbit), "x_norm": float(np.linalg.norm(orbit.x0[plain.ACTIVE])),
            "transitions_per_period": orbit.transitions_per_period, "periods": orbit.periods}


def _rho(orbit: PeriodicOrbit) -> float:
    m = orbit.floquet_multipliers
    return float(max(abs(x) for x in m)) if len(m) else float("nan")


# (b) --------------------------------------------------------------------------------------

def sweep_work(b: Bench, single_res: dict[str, Any]) -> dict[str, Any]:
    """The sweep: pwsys on all points; the hand-written approaches once per subset point."""
    s = b.s
    values = np.linspace(1.0, 40.0, s.num)
    subset = values[::s.stride]
    rows = []
    progress(f"(b) {s.num}-point sweep: pwsys x{s.fast_repeat}")
    # One untimed run first: it loads the sweep's parts from the JIT cache (the cold and
    # warm start are timed on their own, in fresh processes).
    t_c, res_c = timed(lambda: b.pwsys_sweep(values), s.fast_repeat)
    rows.append(_sweep_row("pwsys sweep (compiled kernel)", "pwsys_compiled", t_c, res_c,
                           s.num))
    exact = {float(p.value): p for p in res_c.points}
    points: list[dict[str, Any]] = [{"f": float(f)} for f in subset]
    progress(f"(b) plain approach on {len(subset)} points")
    rows.append(_per_point_rows(
        "plain: solve_ivp RK45 + events, restarts", "plain", subset, points,
        lambda f: plain.steady_state(b.driveline(f)), s.num))
    progress(f"(b) smoothed LSODA on {len(subset)} points")
    rows.append(_per_point_rows(
        "smoothed tanh: solve_ivp LSODA (hand-written)", "smooth_lsoda", subset, points,
        lambda f: smoothed.steady_state(b.driveline(f), "LSODA", SIGMA), s.num))
    if any(r["key"] == "smooth_rk45" for r in single_res["rows"]):
        rows.append(_rk45_sweep(b, subset, points, exact, single_res))
    return {"num": s.num, "subset": subset.tolist(), "rows": rows, "points": points,
            "pwsys_compiled": res_c}


def _sweep_row(approach: str, key: str, t: Timing, res: SweepResult, num: int
               ) -> dict[str, Any]:
    failed = sum(not p.converged for p in res.points)
    return row(approach, key, t, per_point=t.scaled(1 / num).as_dict(), points_run=num,
               failed=failed,
               note=f"all {num} points, continuation" + (f", {failed} not periodic"
                                                         if failed else ""))


def _per_point_rows(approach: str, key: str, subset: np.ndarray, points: list[dict[str, Any]],
                    run: Callable[[float], Any], num: int) -> dict[str, Any]:
    """Each subset point once (from rest); the per-point times, extrapolated to ``num``."""
    times = []
    for f, pt in zip(subset, points, strict=True):
        t = time.perf_counter()
        res = run(float(f))
        times.append(time.perf_counter() - t)
        pt[key] = {"time": times[-1], "d2_max": res.d2_max, "periods": res.periods,
                   "converged": res.converged, "x0": res.x0.tolist(),
                   "x_active_norm": float(np.linalg.norm(res.x0[plain.ACTIVE]))}
    per = Timing(times)
    total = Timing([float(np.mean(times)) * num])
    return row(approach, key, total, estimated=True, per_point=per.as_dict(),
               points_run=len(subset),
               note=f"{len(subset)} points run once each; {num}-point figure = mean x {num}")


def _rk45_sweep(b: Bench, subset: np.ndarray, points: list[dict[str, Any]],
                exact: dict[float, Any], single_res: dict[str, Any]) -> dict[str, Any]:
    """RK45 on the smoothed model, estimated per point from its cost per simulated second.

    RK45 is stability limited near zero slip speed, so its cost per simulated
    second depends on the regime: it is measured at 7 Hz (stick-slip, from (a))
    and at one subset point that sticks throughout (exact orbit without
    transitions; not with ``--quick``, where the 7 Hz cost serves both), and each
    point's estimate is (LSODA periods + 1) x T x that cost.
    """
    rk_single = next(r for r in single_res["rows"] if r["key"] == "smooth_rk45")
    c_slip = rk_single["per_sim_second"]
    stick = [f for f in subset if exact[float(f)].transitions_per_period == 0
             and b.s.rk45_stick]
    c_stick, f_stick, d2_stick = c_slip, None, float("nan")
    if stick:
        f_stick = float(min(stick, key=lambda f: abs(f - 25.0)))
        progress(f"(b) smoothed RK45: one period at {f_stick:.4g} Hz (stick regime)")
        x0 = np.array(next(pt for pt in points if pt["f"] == f_stick)["smooth_lsoda"]["x0"])
        times, _, d2_stick = smoothed.period_cost(b.driveline(f_stick), "RK45", x0, SIGMA)
        c_stick = float(np.median(times)) * f_stick
    est = []
    for f, pt in zip(subset, points, strict=True):
        c = c_stick if exact[float(f)].transitions_per_period == 0 else c_slip
        est.append((pt["smooth_lsoda"]["periods"] + 1) / float(f) * c)
        pt["smooth_rk45"] = {"time": est[-1], "estimated": True}
    per = Timing(est)
    return row("smoothed tanh: solve_ivp RK45 (hand-written)", "smooth_rk45",
               Timing([float(np.mean(est)) * b.s.num]), estimated=True,
               per_point=per.as_dict(), points_run=0, cost_per_sim_second={
                   "stick_slip_7Hz": c_slip, "stick": c_stick, "stick_f": f_stick},
               d2_max_stick=d2_stick,
               note=f"est. (periods + 1) x T x cost per simulated s: {c_slip:.0f} s/s with "
                    f"slip (7 Hz), {c_stick:.0f} s/s sticking"
                    + (f" ({f_stick:.4g} Hz)" if f_stick else ""))


# (c) --------------------------------------------------------------------------------------

def scaling(b: Bench, sweep_res: dict[str, Any]) -> dict[str, Any]:
    """pwsys sweep time against points and workers."""
    s = b.s
    rows = []
    base = {r["key"]: r for r in sweep_res["rows"]}
    for n in s.scaling_points:
        for w in s.workers:
            cell = {"points": n, "workers": w}
            if n == s.num and w == 1:  # measured in (b) already
                t = Timing(base["pwsys_compiled"]["timing"]["times"])
                rows.append({**cell, "timing": t.as_dict(), "per_point": t.median / n,
                             "note": "from (b)"})
                continue
            if b.elapsed() > s.deadline:
                rows.append({**cell, "timing": None,
                             "note": f"skipped: benchmark past {s.deadline:.0f} s"})
                continue
            progress(f"(c) scaling: {n} points, {w} worker(s)")
            values = np.linspace(1.0, 40.0, n)
            t, _ = timed(lambda v=values, w=w: b.pwsys_sweep(v, w), s.scaling_repeat,
                         budget=s.scaling_budget, warmup=False)
            rows.append({**cell, "timing": t.as_dict(), "per_point": t.median / n,
                         "note": "incl. process-pool start" if w > 1 else ""})
    return {"rows": rows}


# (d) --------------------------------------------------------------------------------------

def accuracy_work(b: Bench, single_res: dict[str, Any], sweep_res: dict[str, Any]
                  ) -> dict[str, Any]:
    """d2 max of every approach against pwsys, and the PASS/FAIL check.

    The exact reference at each subset point is pwsys's steady state found from rest
    (no continuation); the sweep's orbit there (continued from its neighbours) is
    compared with it too, within the shooting tolerance.
    """
    f = single_res["f"]
    exact = single_res["exact_d2_max"]
    info = single_res["orbit"]
    at_f = []
    for r in single_res["rows"]:
        if r.get("d2_max") is None or r["key"] == "pwsys_compiled":
            continue
        at_f.append({"approach": r["approach"], "key": r["key"],
                     **accuracy.errors(r["d2_max"], exact)})
    checks = []
    pl = next(r for r in single_res["rows"] if r["key"] == "plain")
    checks.append(accuracy.compare("plain vs pwsys", f, pl["d2_max"] if pl["converged"]
                                   else float("nan"), exact, accuracy.plain_tolerance(
                                       exact, pl["x_active_norm"], info["rho"])))
    progress("(d) exact references at the subset points")
    comp = {float(p.value): p for p in sweep_res["pwsys_compiled"].points}
    worst: dict[str, dict[str, float]] = {}
    for pt in sweep_res["points"]:
        orbit = b.pwsys_steady(pt["f"])
        ex = orbit.outputs["delta2"].max
        oi = _orbit_info(orbit)
        pt["exact"] = {"d2_max": ex, **oi}
        for key in ("plain", "smooth_lsoda"):
            e = accuracy.errors(pt[key]["d2_max"], ex)
            pt[key].update(abs_err=e["abs_err"], rel_err=e["rel_err"])
            w = worst.setdefault(key, {"abs_err": 0.0, "rel_err": 0.0})
            w["abs_err"] = max(w["abs_err"], e["abs_err"])
            w["rel_err"] = max(w["rel_err"], e["rel_err"])
        plp = pt["plain"]
        checks.append(accuracy.compare(
            "plain vs pwsys", pt["f"], plp["d2_max"] if plp["converged"] else float("nan"),
            ex, accuracy.plain_tolerance(ex, plp["x_active_norm"], oi["rho"])))
        if pt["f"] in comp and comp[pt["f"]].converged:
            checks.append(accuracy.compare(
                "sweep vs steady_state", pt["f"], comp[pt["f"]].outputs["delta2"]["max"], ex,
                accuracy.orbits_tolerance(ex, oi["x_norm"], oi["rho"])))
    return {"f": f, "exact_d2_max": exact, "at_f": at_f, "subset_worst": worst,
            "checks": checks, "passed": all(c["ok"] for c in checks),
            "tolerance": "|d2_plain - d2_pwsys| <= 1e-6 |x| / (1 - rho) "
                         "+ 10 (1e-8 |d2| + 1e-10); sweep vs steady_state: "
                         "2e-10 (1 + |x|) / (1 - rho)"}


# (e) --------------------------------------------------------------------------------------

def simulate_work(b: Bench) -> dict[str, Any]:
    """The README's first command as ``pwsys.simulate`` (no JSON writing), timed."""
    r = README_RUN
    progress(f"(e) simulate: driveline, f = {r['f']:g} Hz, {r['t_end']:g} s, "
             f"dt_out = {r['dt_out']:g}")

    def run() -> pwsys.Trajectory:
        return pwsys.simulate(b.cm, r["t_end"], params={"f": r["f"]}, dt_out=r["dt_out"])

    t, traj = timed(run, b.s.fast_repeat)
    return {**r, "samples": len(traj.t), "transitions": len(traj.transitions),
            "status": traj.status,
            "rows": [row("pwsys simulate (compiled kernel)", "pwsys_compiled", t,
                         note=f"{len(traj.t)} samples, {len(traj.transitions)} transitions, "
                              "after one warm-up call; without writing JSON")]}

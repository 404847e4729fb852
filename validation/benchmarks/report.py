"""The benchmark's tables: Markdown pipe tables, aligned so that they read as text too.

The whole block printed by :func:`render` can be pasted into the README's
"Performance" section unchanged.
"""

from __future__ import annotations

import math
from typing import Any

from .machine import summary


def fmt_s(x: float | None) -> str:
    """A duration with a unit that keeps three significant digits."""
    if x is None or not math.isfinite(x):
        return "–"
    if x >= 100:
        return f"{x:.0f} s"
    if x >= 1:
        return f"{x:.3g} s"
    if x >= 1e-3:
        return f"{x * 1e3:.3g} ms"
    return f"{x * 1e6:.3g} µs"


def fmt_range(t: dict[str, Any] | None) -> str:
    if not t:
        return "–"
    if t["n"] == 1:
        return "(n=1)"
    return f"{fmt_s(t['min'])}–{fmt_s(t['max'])} (n={t['n']})"


def table(headers: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown pipe table with padded columns."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    return [line(headers), "|" + "|".join("-" * (w + 2) for w in widths) + "|",
            *(line(r) for r in rows)]


def _ratio(t: dict[str, Any] | None, best: float) -> str:
    if not t or not math.isfinite(best) or best <= 0:
        return "–"
    return f"{t['median'] / best:.3g}x"


def _best(rows: list[dict[str, Any]], field: str = "timing") -> float:
    meds = [r[field]["median"] for r in rows if r.get(field)]
    return min(meds) if meds else float("nan")


def _median(r: dict[str, Any], field: str = "timing") -> str:
    t = r.get(field)
    if not t:
        return "not available"
    return ("~" if r.get("estimated") else "") + fmt_s(t["median"])


def single_table(single: dict[str, Any]) -> list[str]:
    best = _best(single["rows"])
    out = [[r["approach"], _median(r), fmt_range(r["timing"]), _ratio(r["timing"], best),
            r["note"]] for r in single["rows"]]
    return table(["approach", "median", "min–max", "x fastest", "note"], out)


def sweep_table(sw: dict[str, Any]) -> list[str]:
    rows = sw["rows"]
    best = _best(rows)
    out = []
    for r in rows:
        per = r.get("per_point")
        per_cell = "not available" if not r["available"] else (
            ("~" if r["key"] == "smooth_rk45" else "") + fmt_s(per["median"]))
        out.append([r["approach"], per_cell, fmt_range(per) if r["key"] != "smooth_rk45"
                    else ("est. " + fmt_range(per) if per else "–"),
                    _median(r), _ratio(r["timing"], best), r["note"]])
    return table(["approach", "per point", "per point min–max",
                  f"{sw['num']}-point sweep", "x fastest", "note"], out)


def scaling_table(sc: dict[str, Any]) -> list[str]:
    out = []
    for r in sc["rows"]:
        t = r["timing"]
        out.append([str(r["points"]), str(r["workers"]),
                    fmt_s(t["median"]) if t else "–", fmt_range(t),
                    fmt_s(r["per_point"]) if t else "–", r["note"]])
    return table(["points", "workers", "median", "min–max", "per point", "note"], out)


def simulate_table(sim: dict[str, Any]) -> list[str]:
    out = [[r["approach"], _median(r), fmt_range(r["timing"]), r["note"]] for r in sim["rows"]]
    return table(["approach", "median", "min–max", "note"], out)


def compile_table(comp: dict[str, Any] | None) -> list[str]:
    if comp is None:
        return ["(compile time not measured: --quick)"]
    out = []
    for name, c in (("cold (empty NUMBA_CACHE_DIR)", comp["cold"]),
                    ("warm start (default cache)", comp["warm"])):
        if not c.get("available"):
            out.append([name, "–", "–", "–", c.get("message", "")])
        else:
            out.append([name, fmt_s(c["import"]), fmt_s(c["first_call"]),
                        fmt_s(c["second_call"]), c.get("note", "")])
    return table(["fresh process", "import pwsys", "first steady state", "second", "note"],
                 out)


def accuracy_table(acc: dict[str, Any]) -> list[str]:
    out = [[a["approach"], f"{a['value']:.10f}", f"{a['abs_err']:.2e}",
            f"{a['rel_err']:.2e}"] for a in acc["at_f"]]
    lines = table(["approach", f"d2 max at {acc['f']:g} Hz (rad)", "abs err", "rel err"], out)
    lines.append("")
    lines.append(f"pwsys exact: d2 max = {acc['exact_d2_max']:.10f} rad")
    for key, w in acc["subset_worst"].items():
        lines.append(f"worst over the sweep subset, {key}: abs {w['abs_err']:.2e}, "
                     f"rel {w['rel_err']:.2e}")
    return lines


def check_lines(acc: dict[str, Any]) -> list[str]:
    bad = [c for c in acc["checks"] if not c["ok"]]
    worst = max(acc["checks"], key=lambda c: c["abs_err"] / c["tol"] if c["tol"] else 0)
    lines = [f"accuracy check ({len(acc['checks'])} comparisons; {acc['tolerance']}): "
             + ("PASS" if not bad else "FAIL"),
             f"  tightest: {worst['what']} at {worst['f']:.4g} Hz, |err| {worst['abs_err']:.2e}"
             f" <= tol {worst['tol']:.2e}" if worst["ok"] else ""]
    for c in bad:
        lines.append(f"  FAIL {c['what']} at {c['f']:.4g} Hz: {c['value']:.10g} vs "
                     f"{c['exact']:.10g}, |err| {c['abs_err']:.2e} > tol {c['tol']:.2e}")
    return [ln for ln in lines if ln]


def render(rep: dict[str, Any]) -> str:
    """All tables of a report, as Markdown."""
    sw = rep["sweep"]
    sim = rep["simulate"]
    lines = [f"Machine: {summary(rep['machine'])}.",
             f"Run: `{rep['command']}`, wall time {rep['wall_time']:.0f} s"
             + (" (--quick)" if rep["settings"]["quick"] else "") + ".", "",
             f"**(a) One steady state at {rep['single']['f']:g} Hz**", "",
             *single_table(rep["single"]), "",
             f"**(b) Sweep f = linspace(1, 40, {sw['num']})** (hand-written approaches on "
             f"every {rep['settings']['stride']}th value, from rest; `~` = extrapolated or "
             "estimated)", "",
             *sweep_table(sw), "",
             "**(c) pwsys scaling with points and workers**", "",
             *scaling_table(rep["scaling"]), "",
             "**Kernel start-up** (first steady state in a fresh process, 7 Hz)", "",
             *compile_table(rep.get("compile")), "",
             "**(d) Accuracy** (against pwsys's exact d2 max)", "",
             *accuracy_table(rep["accuracy"]), "",
             *check_lines(rep["accuracy"]), "",
             f"**(e) One run: the README's first command** (`pwsys simulate "
             f"models/driveline.yaml -p f={sim['f']:g} --t-end {sim['t_end']:g} --dt-out "
             f"{sim['dt_out']:g}`, as `pwsys.simulate` in this process)", "",
             *simulate_table(sim)]
    return "\n".join(lines) + "\n"

"""Print the table of hostile runs: what each gets, how long it takes, how much memory.

Each row runs the installed ``pwsys`` in a fresh process (so the time includes
starting Python, about 2 s here) and reads its exit code, first line of output
and peak memory (``wait4``'s ``ru_maxrss``). Run from the repository root:
``python -m validation.hostile_table``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .bad_input_table import code_cell

ROOT = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"^\s*\w+: \d+/\d+ ")  # a progress bar's line
DRIVELINE = "models/driveline.yaml"
OSCILLATOR = ROOT / "tests" / "models" / "coulomb_oscillator.yaml"


def _variant(folder: Path, name: str, *edits: tuple[str, str]) -> str:
    text = OSCILLATOR.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = folder / name
    path.write_text(text)
    return str(path)


def cases(folder: Path) -> list[tuple[str, list[str]]]:
    free_k = ("k:  {value: 100, unit: N/m, positive: true}", "k:  {value: 100, unit: N/m}")
    chain = "\n".join(f"  d{i}: d{i - 1}*d{i - 1}" if i else "  d0: x + 1" for i in range(20))
    defs = ("definitions:                          # shorthand, substituted where used\n"
            "  spring: k*x + c*v", "definitions:\n  spring: k*x + c*v\n" + chain)
    out = ("  power_lost: c*v**2 + Ff*v", "  power_lost: c*v**2 + Ff*v\n  chain: d19")
    flat = " + ".join(f"{'x' if i % 2 else 'v'}*{i}" for i in range(200))
    model = folder / "M.yaml"
    model.write_text((ROOT / DRIVELINE).read_text())
    link = folder / "link.json"
    link.symlink_to(folder / "target.json")
    deep = folder / "deep.yaml"
    deep.write_text("model: deep\nstates: " + "[" * 2000 + "]" * 2000 + "\n")
    fifo = folder / "fifo.yaml"
    os.mkfifo(fifo)
    resonance = ["-p", "c=0", "-p", "F=2.5", "-p", "f=1.5915494309189535"]
    relay = folder / "relay.yaml"
    relay.write_text("model: relay\nparameters: {k: 1.0, h: 1.0e-6}\nstates: {x: }\nmodes:\n"
                     "  down:\n    flow: {x: -k}\n    transitions: [{to: up, guard: x + h, "
                     "direction: falling}]\n  up:\n    flow: {x: k}\n    transitions: [{to: "
                     "down, guard: x - h, direction: rising}]\ninitial: {mode: down, state: "
                     "{x: 0}}\n")
    return [
        ("Den Hartog at exact resonance (beta = 1, F/P = 0.5)",
         ["steady", str(OSCILLATOR), *resonance]),
        ("a tolerance below rounding", ["steady", DRIVELINE, "-p", "f=7", "--tol", "1e-18"]),
        ("--n-max 0", ["steady", DRIVELINE, "--n-max", "0"]),
        ("a run to t = 6e8 s (not Zeno; stops at its event bound)",
         ["simulate", DRIVELINE, "--t-end", "6e8", "--dt-out", "1e6", "--max-events", "3000"]),
        ("clearance sweep, 171 points (attracting orbits only)",
         ["sweep", "models/clearance.yaml", "--param", "omega", "--range", "0.3", "2.0",
          "--num", "171", "--outputs", "x", "--json", str(folder / "c.json")]),
        ("steady -p f=1e-6 (a period of 1e6 s), bound 5 s",
         ["steady", DRIVELINE, "-p", "f=1e-6", "--max-wall", "5"]),
        ("steady, stiffness 1e12", ["steady", str(OSCILLATOR), "-p", "k=1e12"]),
        ("a relay chattering every 4 µs, 10 s (the default event bound)",
         ["simulate", str(relay), "--t-end", "10"]),
        ("negative stiffness in steady",
         ["steady", _variant(folder, "negk.yaml", free_k), "-p", "k=-100"]),
        ("steady of a model without harmonic input",
         ["steady", _variant(folder, "free.yaml", ("P: {value: P0*cos(w*t), unit: N}",
                                                  "P: {value: P0, unit: N}"))]),
        ("--json that is the model file",
         ["simulate", str(model), "--t-end", "0.1", "--json", str(model)]),
        ("--json and --checkpoint on one file",
         ["sweep", DRIVELINE, "--param", "f", "--range", "5", "6", "--num", "2", "--json",
          str(folder / "r.json"), "--checkpoint", str(folder / "r.json")]),
        ("--json through a symbolic link (written through)",
         ["simulate", DRIVELINE, "--t-end", "0.05", "--json", str(link)]),
        ("--json /dev/null (written in place)",
         ["simulate", DRIVELINE, "--t-end", "0.05", "--json", "/dev/null"]),
        ("--json /dev/full (a full disk)",
         ["simulate", DRIVELINE, "--t-end", "0.05", "--json", "/dev/full"]),
        ("--plot out.txt", ["sweep", DRIVELINE, "--param", "f", "--range", "1", "40", "--num",
                            "200", "--plot", str(folder / "out.txt")]),
        ("--num 1000000000", ["sweep", DRIVELINE, "--param", "f", "--range", "1", "40",
                              "--num", "1000000000"]),
        ("--workers 1000 for 3 points",
         ["sweep", DRIVELINE, "--param", "f", "--range", "5", "7", "--num", "3", "--workers",
          "1000"]),
        ("--range 10 1 (a descending sweep)",
         ["sweep", DRIVELINE, "--param", "f", "--range", "10", "1", "--num", "4"]),
        ("a sweep where every point fails", ["sweep", DRIVELINE, "--param", "K", "--range",
                                             "-10", "-5", "--num", "3"]),
        ("the same -p twice",
         ["simulate", DRIVELINE, "--t-end", "0.1", "-p", "f=5", "-p", "f=6"]),
        ("/dev/zero as the model", ["check", "/dev/zero"]),
        ("/dev/urandom as the model", ["check", "/dev/urandom"]),
        ("a FIFO as the model", ["check", str(fifo)]),
        ("2,000 nested '[' in the YAML", ["check", str(deep)]),
        ("20 definitions, each the square of the last",
         ["check", _variant(folder, "chain.yaml", defs, out)]),
        ("a flat sum of 200 terms",
         ["check", _variant(folder, "flat.yaml", ("  power_lost: c*v**2 + Ff*v",
                                                  f"  power_lost: c*v**2 + Ff*v\n"
                                                  f"  flat: {flat}"))]),
        ("an undefined name of 300,000 characters",
         ["check", _variant(folder, "long.yaml", ("  power_lost: c*v**2 + Ff*v",
                                                  "  power_lost: c*v**2 + " + "q" * 300_000))]),
        ("ESC[2J and an OSC title in the description",
         ["check", _variant(folder, "esc.yaml", (
             "description: 1-dof oscillator with a Coulomb contact that can stick.",
             'description: "\\e[2J\\e]0;pwned\\a oscillator"'))]),
        ("a guard identically zero at the defaults",
         ["check", _variant(folder, "idle.yaml",
                            ("guard: P - spring - F         # fires when this crosses zero ...",
                             "guard: c*v + c*x"),
                            ("c:  {value: 0.2, unit: N s/m, min: 0}",
                             "c:  {value: 0, unit: N s/m, min: 0}"))]),
    ]


def measure(argv: list[str], folder: Path) -> tuple[int, str, float, float]:
    """Exit code, first line said, wall time (s) and peak memory (MB) of one run."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t = time.monotonic()
        p = subprocess.Popen([sys.executable, "-P", "-m", "pwsys", *argv], cwd=ROOT,
                             stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(p.pid, 0)
        wall = time.monotonic() - t
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        said = [ln for ln in (err.read() + out.read()).splitlines()
                if ln.strip() and not ln.startswith(("pwsys: compiling", "usage:"))
                and not PROGRESS.match(ln)]
    pick = [ln for ln in said if any(w in ln for w in ("pwned", "error", "warning", "failed"))]
    first = (pick or said or [""])[0]
    first = first.replace(str(folder) + "/", "")
    return p.returncode, first, wall, usage.ru_maxrss / 1024


def table() -> str:
    lines = ["| hostile run | exit | first line | time (s) | peak memory (MB) |",
             "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for what, argv in cases(folder):
            rc, first, wall, mb = measure(argv, folder)
            lines.append(f"| {what} | {rc} | {code_cell(first, 150)} | {wall:.1f} | {mb:.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    os.chdir(ROOT)
    print(table())

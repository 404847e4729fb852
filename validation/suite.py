"""The pwsys validation suite: the paper's figures and claims, reproduced and checked.

Entry point (the ``pwsys validate`` command is wired to it)::

    from validation.suite import run
    exit_code = run("/tmp/val")                  # every case
    exit_code = run("/tmp/val", ["clearance"])   # some cases

or, from the repository root with pwsys installed, ``python -m validation /tmp/val
[--case NAME ...]`` (``python -m validation.suite`` is the same).

Each case (``validation/cases/``) reproduces one figure or claim of Duan &
Singh, J. Sound Vib. 289 (2006) 657-688, writes one PNG figure into the
output directory and returns its checks. The suite writes
``<out_dir>/report.md`` (one table row per check: case, figure, metric,
threshold, measured, PASS/FAIL, and a header line with the total time),
prints progress per case to standard error and a one-line summary to
standard output. The exit code is 0 if no check failed (a documented deviation -- a qualitative
claim of the paper the model does not bear out, see :class:`~validation.registry.Check`
-- is reported, not failed), else 1.

Figures are plain :class:`matplotlib.figure.Figure` objects written to PNG files:
the suite needs no display and does not touch pyplot's backend.
"""

from __future__ import annotations

import argparse
import platform
import re
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

from .registry import CASES, Case, Check

__all__ = ["CaseResult", "available_cases", "main", "readme_snippet", "run"]

HEARTBEAT = 10.0  # seconds between the progress lines of a long case


@dataclass
class CaseResult:
    """What one case produced."""

    case: Case
    checks: list[Check] = field(default_factory=list)
    seconds: float = 0.0
    error: str = ""

    @property
    def passed(self) -> bool:
        """No check failed (documented deviations aside)."""
        return bool(self.checks) and not any(c.failed for c in self.checks)

    @property
    def verdict(self) -> str:
        deviations = sum(c.verdict == "DEVIATION" for c in self.checks)
        if not self.passed:
            return "FAIL"
        return f"PASS ({deviations} documented deviation{'s' * (deviations > 1)})" \
            if deviations else "PASS"


def available_cases() -> list[Case]:
    """All registered cases, in the issue's numbering order."""
    from . import cases  # noqa: F401  (registers the cases)

    return sorted(CASES.values(), key=lambda c: (c.number, c.name))


def _select(names: Sequence[str] | None) -> list[Case]:
    every = available_cases()
    if not names:
        return every
    known = {c.name: c for c in every}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown validation case(s) {', '.join(unknown)}; "
                         f"known: {', '.join(known)}")
    return [known[n] for n in names]


def _run_case(case: Case, out: Path) -> CaseResult:
    fig = out / case.figure
    if fig.exists():
        fig.unlink()  # a stale figure must not pass for a new one
    result = CaseResult(case)
    start = time.perf_counter()
    done = threading.Event()

    def heartbeat() -> None:  # a long case says it is still at work
        while not done.wait(HEARTBEAT):
            print(f"    ... {case.name}: {time.perf_counter() - start:.0f} s", file=sys.stderr,
                  flush=True)

    beat = threading.Thread(target=heartbeat, daemon=True)
    beat.start()
    try:
        with matplotlib.rc_context():  # a case's figure style does not leak into the caller
            checks = list(case.func(fig))
        if not checks:
            checks = [Check("case returned checks", ">= 1 check", "0", False)]
        result.checks = checks
    except Exception as exc:  # a broken case is a FAIL row, never the end of the run
        result.error = "".join(traceback.format_exception(exc))
        result.checks = [Check("case completed without an exception", "no exception",
                               f"{type(exc).__name__}: {exc}".replace("\n", " ")[:200],
                               False)]
    finally:
        done.set()
        beat.join()
    if not fig.exists():
        result.checks.append(Check("figure written", "PNG file exists", "missing", False))
    result.seconds = time.perf_counter() - start
    return result


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def report_markdown(results: Sequence[CaseResult], total: float) -> str:
    """The report: a header line with the total time, then one table row per check."""
    n_checks, n_pass, n_dev, n_fail = _counts(results)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# pwsys validation report",
        "",
        f"Total time {total:.1f} s; {len(results)} cases, {n_checks} checks, "
        f"{n_pass} PASS, {n_fail} FAIL, {n_dev} DEVIATION (documented) ({stamp}; Python "
        f"{platform.python_version()}, {platform.machine()}).",
        "",
        "| case | figure | metric | threshold | measured | PASS/FAIL |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        for c in r.checks:
            lines.append(f"| {r.case.name} | [{r.case.figure}]({r.case.figure}) | "
                         f"{_cell(c.metric)} | {_cell(c.threshold)} | {_cell(c.measured)} | "
                         f"{c.verdict} |")
    lines += ["", "| case | what it checks | time (s) | checks | result |",
              "|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.case.name} | {_cell(r.case.doc)} | {r.seconds:.1f} | "
                     f"{len(r.checks)} | {r.verdict} |")
    deviations = [(r.case.name, c) for r in results for c in r.checks
                  if c.verdict == "DEVIATION"]
    if deviations:
        lines += ["", "Documented deviations (claims of the paper the model does not bear "
                      "out as read here; they do not fail the suite):", ""]
        lines += [f"* `{name}`, {c.metric}: {c.deviation}" for name, c in deviations]
    return "\n".join(lines) + "\n"


def _counts(results: Sequence[CaseResult]) -> tuple[int, int, int, int]:
    """Checks, PASS, DEVIATION and FAIL over the results."""
    verdicts = [c.verdict for r in results for c in r.checks]
    return (len(verdicts), verdicts.count("PASS"), verdicts.count("DEVIATION"),
            verdicts.count("FAIL"))


def readme_snippet(report: str, command: str) -> str:
    """The report as a README section: the command, the summary line and the table.

    Figure links become plain file names (they live in the run's output directory).
    """
    lines = report.splitlines()
    summary = next(ln for ln in lines if ln.startswith("Total time "))
    start = lines.index("| case | figure | metric | threshold | measured | PASS/FAIL |")
    table = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        table.append(re.sub(r"\[([^\]]+\.png)\]\(\1\)", r"`\1`", ln))
    return "\n".join(["## Validation against the paper", "", "```bash", command, "```", "",
                      summary, "", *table]) + "\n"


def run(out_dir: str, cases: list[str] | None = None) -> int:
    """Run the validation cases and write figures and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Output directory (created if needed).
    cases : list of str, optional
        Names of the cases to run (default: all, in order).

    Returns
    -------
    int
        0 if no check failed (documented deviations aside), else 1.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    selected = _select(cases)
    results: list[CaseResult] = []
    t_start = time.perf_counter()
    for k, case in enumerate(selected, 1):
        print(f"[{k}/{len(selected)}] {case.name}: {case.title} ...", file=sys.stderr,
              flush=True)
        res = _run_case(case, out)
        results.append(res)
        fails = [c for c in res.checks if not c.passed]
        print(f"[{k}/{len(selected)}] {case.name}: {len(res.checks)} checks, "
              f"{res.verdict if res.passed else f'{sum(c.failed for c in fails)} FAIL'} "
              f"({res.seconds:.1f} s)", file=sys.stderr, flush=True)
        for c in fails:
            print(f"    {c.verdict} {c.metric}: measured {c.measured}, threshold "
                  f"{c.threshold}" + (f" ({c.deviation})" if c.deviation else ""),
                  file=sys.stderr, flush=True)
        if res.error:
            print(res.error, file=sys.stderr, flush=True)
    total = time.perf_counter() - t_start
    report = out / "report.md"
    report.write_text(report_markdown(results, total), encoding="utf-8")
    n_checks, n_pass, n_dev, n_fail = _counts(results)
    print(f"validation: {len(results)} cases, {n_checks} checks, {n_pass} PASS, {n_fail} FAIL, "
          f"{n_dev} documented deviation(s) in {total:.1f} s; report {report}")
    return 0 if n_fail == 0 else 1


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m validation [OUT_DIR] [--case NAME ...] [--list] [--snippet FILE]``."""
    ap = argparse.ArgumentParser(prog="python -m validation",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", default="validation_out",
                    help="directory for the figures and report.md")
    ap.add_argument("--case", action="append", dest="cases", metavar="NAME",
                    help="run only this case (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--snippet", metavar="FILE",
                    help="also write the report as a README section to FILE")
    args = ap.parse_args(argv)
    if args.list:
        for c in available_cases():
            print(f"{c.number:2d}  {c.name:32s} {c.title}")
        return 0
    try:
        code = run(args.out_dir, args.cases)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.snippet:
        report = (Path(args.out_dir) / "report.md").read_text(encoding="utf-8")
        command = (f"python -m validation {args.out_dir}   # or: python -c \"from "
                   f"validation.suite import run; raise SystemExit(run('{args.out_dir}'))\"")
        Path(args.snippet).write_text(readme_snippet(report, command), encoding="utf-8")
    return code


if __name__ == "__main__":
    raise SystemExit(main())

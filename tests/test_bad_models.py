"""Error handling of ``pwsys check`` / ``pwsys simulate`` on bad model files.

The contract under test
-----------------------
For a bad model, ``pwsys check MODEL`` and ``pwsys simulate MODEL ...``

* exit with code 2;
* print nothing on stdout and one line per problem on stderr, formatted
  ``FILE:LINE: message`` where ``FILE`` is the path exactly as given on the
  command line and ``LINE`` is the 1-based line of the offending item;
* never print a Python traceback;
* never execute anything found in the file.

Problems that belong to the file as a whole and have no meaningful line (the
file does not exist, is a directory, is too large, is not UTF-8, expands like
an alias bomb, is empty) are printed as ``FILE: message``; if such a
diagnostic carries a line anyway it must be line 1.

The corpus
----------
``tests/bad_models/*.yaml`` holds one small model per kind of mistake, each
derived from the valid ``tests/good_models/block.yaml`` with exactly one
thing broken. Every file starts with a header::

    # expect: <substring>     one or more lines; all must appear in one diagnostic
    # line: N [M ...]         that diagnostic must point at one of these lines
    # kind: <what is wrong>

Behaviour pwsys gets wrong today is listed in :data:`KNOWN` and marked
``xfail(strict=True)``, so the suite stays green and a fix shows up as XPASS.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

from pwsys import cli

HERE = Path(__file__).resolve().parent
BAD = HERE / "bad_models"
GOOD = HERE / "good_models" / "block.yaml"
MARKER = "pwsys_injection_marker"  # the corpus' injection attempts would create this file
SUBPROCESS_TIMEOUT = 20


# --------------------------------------------------------------------------- corpus
@dataclass(frozen=True)
class Case:
    path: Path
    expects: tuple[str, ...]
    lines: tuple[int, ...]
    kind: str

    @property
    def name(self) -> str:
        return self.path.stem


def _read_case(path: Path) -> Case:
    expects, lines, kind = [], (), ""
    for raw in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if not raw.startswith("# "):
            break
        key, _, value = raw[2:].partition(": ")
        if key == "expect":
            expects.append(value)
        elif key == "line":
            lines = tuple(int(v) for v in value.split())
        elif key == "kind":
            kind = value
    return Case(path, tuple(expects), lines, kind)


CASES = [_read_case(p) for p in sorted(BAD.glob("*.yaml"))]
BY_NAME = {c.name: c for c in CASES}

# Kinds the corpus must cover (the list the maintainer asked for, plus gaps found).
REQUIRED_KINDS = {
    "yaml_syntax_error", "unknown_target", "unreachable_mode", "no_way_out",
    "yaml_duplicate_mode", "duplicate_name_state_parameter", "priority_clash",
    "nonlinear_flow_product", "nonlinear_flow_tanh", "undefined_symbol", "misspelled_key",
    "wrong_direction", "missing_initial_mode", "unknown_initial_mode", "constant_guard",
    "reset_unknown_state", "input_not_harmonic_exp", "input_not_harmonic_t_sin",
    "cyclic_state_in_flow", "flow_unknown_state", "missing_flow", "injection_import",
    "injection_attribute", "injection_lambda", "injection_subscript", "huge_exponent",
    "parameter_cycle", "parameter_nan", "parameter_inf", "parameter_not_positive",
}

# ------------------------------------------------------------- known deficiencies
# (case, test) -> reason; test is "check" (rc 2, format, message, line), "single"
# (exactly one diagnostic line) or "simulate" (same as "check" via `pwsys simulate`).
KNOWN: dict[tuple[str, str], str] = {}


def _known(names: str, tests: str, reason: str) -> None:
    for name in names.split():
        for test in tests.split():
            KNOWN[(name, test)] = reason


def _params(test: str, cases: list[Case] | None = None) -> list:
    out = []
    for c in cases if cases is not None else CASES:
        reason = KNOWN.get((c.name, test))
        marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
        out.append(pytest.param(c, id=c.name, marks=marks))
    return out


# --------------------------------------------------------------------------- helpers
@dataclass
class Result:
    rc: int | None
    out: str
    err: str
    seconds: float


def run_main(capsys: pytest.CaptureFixture[str], *argv: str) -> Result:
    """Run ``pwsys.cli.main`` in-process; an escaping exception becomes a traceback on stderr."""
    capsys.readouterr()
    start = time.monotonic()
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    except Exception:  # what the real process would print before dying with exit 1
        sys.stderr.write(traceback.format_exc())
        rc = 1
    seconds = time.monotonic() - start
    out, err = capsys.readouterr()
    return Result(rc, out, err, seconds)


def run_subprocess(*argv: str, cwd: Path, timeout: float = SUBPROCESS_TIMEOUT,
                   preexec=None) -> Result:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    start = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "pwsys", *argv], capture_output=True, text=True,
                       timeout=timeout, cwd=cwd, env=env, preexec_fn=preexec)
    return Result(p.returncode, p.stdout, p.stderr, time.monotonic() - start)


def diagnostics(res: Result, path: str) -> list[tuple[int | None, str]]:
    """Parse stderr into (line, message); assert every line has the contract's format."""
    text = f"exit code {res.rc}\n--- stdout\n{res.out}\n--- stderr\n{res.err}"
    assert "Traceback" not in res.out + res.err, text
    lines = res.err.splitlines()
    assert lines, "nothing on stderr\n" + text
    pat = re.compile(rf"^{re.escape(path)}(?::(\d+))?: (\S.*)$")
    out = []
    for ln in lines:
        m = pat.match(ln)
        assert m, f"stderr line not 'FILE:LINE: message': {ln!r}\n{text}"
        out.append((int(m[1]) if m[1] else None, m[2]))
    return out


def assert_reports(res: Result, case: Case) -> list[tuple[int | None, str]]:
    """Exit 2, clean stdout, well-formed stderr, the expected message at the expected line."""
    path = str(case.path)
    text = f"exit code {res.rc}\n--- stdout\n{res.out}\n--- stderr\n{res.err}"
    assert res.rc == 2, text
    assert res.out == "", "stdout must stay empty for a bad model\n" + text
    diags = diagnostics(res, path)
    hits = [(ln, msg) for ln, msg in diags if all(e in msg for e in case.expects)]
    assert hits, f"no diagnostic contains all of {case.expects}\n{text}"
    assert any(ln in case.lines for ln, _ in hits), (
        f"expected line {' or '.join(map(str, case.lines))}, got "
        f"{[ln for ln, _ in hits]}\n{text}")
    return diags


@pytest.fixture(autouse=True)
def _in_tmp_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run every test in an empty directory, where an injection would leave its marker."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ----------------------------------------------------------------- corpus sanity
def test_base_model_is_valid(capsys):
    res = run_main(capsys, "check", str(GOOD))
    assert res.rc == 0, res.err
    assert "OK" in res.out
    res = run_main(capsys, "simulate", str(GOOD), "--t-end", "1")
    assert res.rc == 0, res.err


def test_corpus_is_complete_and_well_formed():
    assert REQUIRED_KINDS <= set(BY_NAME), sorted(REQUIRED_KINDS - set(BY_NAME))
    for c in CASES:
        assert c.expects and c.lines and c.kind, f"{c.path.name}: incomplete header"
        n = len(c.path.read_text(encoding="utf-8", errors="replace").splitlines())
        assert all(0 < ln <= n for ln in c.lines), c.path.name
    for key in KNOWN:
        assert key[0] in BY_NAME, f"KNOWN names a missing case {key}"


# ----------------------------------------------------------------------- the corpus
@pytest.mark.parametrize("case", _params("check"))
def test_check_reports_the_problem(capsys, case: Case):
    res = run_main(capsys, "check", str(case.path))
    assert_reports(res, case)
    assert res.seconds < 10, f"took {res.seconds:.1f} s"


@pytest.mark.parametrize("case", _params("single"))
def test_check_prints_one_line_for_one_problem(capsys, case: Case):
    res = run_main(capsys, "check", str(case.path))
    assert res.rc == 2, res.err
    diags = diagnostics(res, str(case.path))
    assert len(diags) == 1, res.err


@pytest.mark.parametrize("case", _params("simulate"))
def test_simulate_reports_the_problem(capsys, case: Case):
    res = run_main(capsys, "simulate", str(case.path), "--t-end", "1")
    assert_reports(res, case)


SUBPROCESS_CASES = ["yaml_syntax_error", "unknown_target", "nonlinear_flow_product",
                    "misspelled_key", "injection_import", "huge_exponent",
                    "parameter_not_positive", "parameter_complex", "yaml_nul_character"]


@pytest.mark.parametrize("case", _params("check", [BY_NAME[n] for n in SUBPROCESS_CASES]))
def test_check_as_subprocess(tmp_path: Path, case: Case):
    res = run_subprocess("check", str(case.path), cwd=tmp_path)
    assert_reports(res, case)
    assert not (tmp_path / MARKER).exists()


# ------------------------------------------------------------------ injections
INJECTIONS = [c for c in CASES if MARKER in c.path.read_text(encoding="utf-8")
              or c.name.startswith("injection_")]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.name) for c in INJECTIONS])
def test_injection_executes_nothing(capsys, tmp_path: Path, case: Case):
    """Never xfail: whatever else is wrong, nothing from the file may run."""
    for command in (["check"], ["simulate", "--t-end", "0.1"]):
        res = run_main(capsys, command[0], str(case.path), *command[1:])
        assert res.rc != 0, res.out
        assert not (tmp_path / MARKER).exists(), f"{case.name}: the injection was executed"
    assert not list(tmp_path.iterdir()), list(tmp_path.iterdir())


def test_injection_executes_nothing_in_subprocess(tmp_path: Path):
    for name in ("injection_import", "injection_in_condition", "yaml_python_tag_sequence"):
        res = run_subprocess("check", str(BY_NAME[name].path), cwd=tmp_path)
        assert res.rc == 2, res.err
        assert "Traceback" not in res.err
        assert not (tmp_path / MARKER).exists(), name


# --------------------------------------------------------------- hostile sizes
@pytest.mark.parametrize("name", ["huge_exponent", "huge_exponent_symbolic",
                                  "expression_too_long", "expression_nested_too_deeply",
                                  "yaml_deep_nesting", "yaml_integer_too_long"])
def test_hostile_expression_is_refused_quickly(capsys, name: str):
    res = run_main(capsys, "check", str(BY_NAME[name].path))
    assert res.rc == 2, res.err
    assert res.seconds < 3, f"{name} took {res.seconds:.1f} s"


def _file_level(res: Result, path: str, *expects: str) -> None:
    """Exit 2, one diagnostic, 'FILE: message' (or FILE:1:), containing ``expects``."""
    text = f"exit code {res.rc}\n--- stdout\n{res.out}\n--- stderr\n{res.err}"
    assert res.rc == 2, text
    assert res.out == "", text
    diags = diagnostics(res, path)
    assert len(diags) == 1, text
    line, msg = diags[0]
    assert line in (None, 1), text
    for e in expects:
        assert e in msg, text


def test_file_that_does_not_exist(capsys, tmp_path: Path):
    path = str(tmp_path / "no_such_model.yaml")
    _file_level(run_main(capsys, "check", path), path, "cannot read")
    _file_level(run_main(capsys, "simulate", path, "--t-end", "1"), path, "cannot read")


def test_directory_instead_of_file(capsys, tmp_path: Path):
    _file_level(run_main(capsys, "check", str(tmp_path)), str(tmp_path), "cannot read")


@pytest.mark.parametrize("text", [
    "", "\n\n", "# only a comment\n",
    "---\n",
], ids=["empty", "blank-lines", "comment-only", "empty-document"])
def test_empty_file(capsys, tmp_path: Path, text: str):
    path = tmp_path / "empty.yaml"
    path.write_text(text, encoding="utf-8")
    _file_level(run_main(capsys, "check", str(path)), str(path), "empty")


def test_file_not_utf8(capsys, tmp_path: Path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(GOOD.read_bytes().replace(b"distance slid", b"distance gliss\xe9"))
    _file_level(run_main(capsys, "check", str(path)), str(path), "UTF-8")


def test_5mb_file_is_refused_quickly(capsys, tmp_path: Path):
    path = tmp_path / "big.yaml"
    text = GOOD.read_text(encoding="utf-8")
    filler = "".join(f"# {i:08d} {'x' * 88}\n" for i in range(5 * 1024 * 1024 // 100))
    path.write_text(text + filler, encoding="utf-8")
    assert path.stat().st_size > 5_000_000
    res = run_main(capsys, "check", str(path))
    _file_level(res, str(path), "MB")
    assert res.seconds < 2, f"took {res.seconds:.1f} s"


def _billion_laughs(path: Path) -> None:
    lines = ['lol0: &lol0 "lol"']
    for i in range(1, 10):
        refs = ", ".join([f"*lol{i - 1}"] * 10)
        lines.append(f"lol{i}: &lol{i} [{refs}]")
    lines.append("model: *lol9")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_alias_bomb_is_refused_in_bounded_time(capsys, tmp_path: Path):
    path = tmp_path / "bomb.yaml"
    _billion_laughs(path)  # 10**9 strings when expanded; the file is < 1 KB
    res = run_main(capsys, "check", str(path))
    _file_level(res, str(path), "alias")
    assert res.seconds < 10, f"took {res.seconds:.1f} s"


def _limit_memory() -> None:  # runs in the child before exec
    limit = 1 << 30  # 1 GiB of address space: pwsys itself needs a few hundred MB
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def test_alias_bomb_is_refused_in_bounded_memory(tmp_path: Path):
    path = tmp_path / "bomb.yaml"
    _billion_laughs(path)
    res = run_subprocess("check", str(path), cwd=tmp_path, preexec=_limit_memory)
    _file_level(res, str(path), "alias")


def test_alias_amplified_model_is_bounded(tmp_path: Path):
    text = GOOD.read_text(encoding="utf-8")
    old = "      - {to: stick, guard: v, direction: rising, reset: {v: 0}}\n"
    refs = ", ".join(["*T"] * 20_000)
    new = ("    transitions: [&T {to: stick, guard: v, direction: rising, reset: {v: 0}}, "
           + refs + "]\n")
    assert text.count("    transitions:\n" + old) == 1
    path = tmp_path / "amplified.yaml"
    path.write_text(text.replace("    transitions:\n" + old, new), encoding="utf-8")
    assert path.stat().st_size < 100_000
    # The bound is relative to a normal check in the same conditions (interpreter start
    # and imports take seconds on a loaded machine); an unbounded expansion takes minutes.
    base = run_subprocess("check", str(GOOD), cwd=tmp_path)
    assert base.rc == 0, base.err
    limit = 3.0 * base.seconds + 3.0
    try:
        res = run_subprocess("check", str(path), cwd=tmp_path, timeout=limit)
    except subprocess.TimeoutExpired:
        pytest.fail(f"`pwsys check` of a 100 KB file ran longer than {limit:.1f} s "
                    f"(a normal check: {base.seconds:.1f} s)")
    assert res.rc in (0, 2) and "Traceback" not in res.err


def test_100_mb_file_is_refused_before_reading(capsys, tmp_path: Path):
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as fh:  # sparse: 100 MB on paper, nothing on disk
        fh.truncate(100 * 2**20)
    start = time.monotonic()
    res = run_main(capsys, "check", str(path))
    assert res.rc == 2 and "MB" in res.err and "Traceback" not in res.err
    assert time.monotonic() - start < 2

"""Bad model files are refused with ``FILE:LINE: message`` diagnostics, never run.

The contract under test
-----------------------
For a bad model, ``pwsys.load(path)`` raises :class:`pwsys.ModelError` whose
text is one line per problem, ``FILE:LINE: message``, where ``FILE`` is the
path exactly as given and ``LINE`` the 1-based line of the offending item
(``diagnostics`` holds the same as ``(file, line, message)``);
``pwsys.loads(text, file)`` names ``file`` instead. A default parameter value
that breaks its own declaration (``positive``, ``min``, a value that is not
finite) is refused at the loaded model's first use with its defaults: the
parameters of a loaded model are still free, and the ``ParameterError`` carries
the declaration's line. Nothing found in a file is ever executed. Problems
that belong to the file as a whole (it does not exist, is a directory, is too
large, is not UTF-8, expands like an alias bomb, is empty) have no line, or
line 1. The command line reports the same (``pwsys check``: exit code 2,
nothing on stdout, the diagnostics on stderr, no traceback), checked on a
sample of the corpus (in-process, and once as ``python -m pwsys``).

The corpus
----------
``tests/bad_models/*.yaml`` holds one small model per kind of mistake, each
derived from the valid ``tests/good_models/block.yaml`` with exactly one
thing broken. Every file starts with a header::

    # expect: <substring>     one or more lines; all must appear in one diagnostic
    # line: N [M ...]         that diagnostic must point at one of these lines
    # kind: <what is wrong>

Among them ``transition_into_nonlinear_mode.yaml``: a linear initial mode
that switches into a ``nonlinear: true`` mode is refused (the exact engine
cannot hand a run to solve_ivp; it was once accepted and the run silently
frozen in the linear mode).
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from helpers import TESTS

import pwsys

BAD = TESTS / "bad_models"
GOOD = TESTS / "good_models" / "block.yaml"
MARKER = "pwsys_injection_marker"  # the corpus' injection attempts would create this file
SUBPROCESS_TIMEOUT = 60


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
    "transition_into_nonlinear_mode",
}


def params(cases: list[Case] | None = None) -> list:
    return [pytest.param(c, id=c.name) for c in (CASES if cases is None else cases)]


# --------------------------------------------------------------------------- helpers
DIAGNOSTIC = r"^{file}(?::(\d+))?: (\S.*)$"


def refusal(path: str | Path, text: str | None = None, file: str | None = None
            ) -> tuple[pwsys.ModelError | pwsys.ParameterError, float]:
    """The error that refuses a model: a ``ModelError`` from loading it, or -- for a
    default parameter value that breaks its own declaration (the parameters of a
    loaded model are still free) -- the ``ParameterError`` of its first use with the
    defaults, which carries the declaration's line."""
    start = time.monotonic()
    try:
        model = pwsys.load(path) if text is None else pwsys.loads(text, file=file or str(path))
    except pwsys.ModelError as exc:
        return exc, time.monotonic() - start
    with pytest.raises(pwsys.ParameterError) as info:
        pwsys.simulate(model, 0.1)
    assert info.value.line is not None, str(info.value)
    with pytest.raises(pwsys.ParameterError):
        model.numeric()
    return info.value, time.monotonic() - start


def diagnostics(exc: pwsys.ModelError | pwsys.ParameterError, file: str
                ) -> list[tuple[int | None, str]]:
    """(line, message) of every line of the error; each must be ``FILE[:LINE]: message``
    and agree with the structured ``diagnostics``."""
    if isinstance(exc, pwsys.ParameterError):
        return [(exc.line, str(exc))]
    text = str(exc)
    pat = re.compile(DIAGNOSTIC.format(file=re.escape(file)))
    out = []
    for ln in text.splitlines():
        m = pat.match(ln)
        assert m, f"not 'FILE:LINE: message': {ln!r}\n{text}"
        out.append((int(m[1]) if m[1] else None, m[2]))
    assert [(d.line, d.message) for d in exc.diagnostics] == out
    assert all(d.file == file for d in exc.diagnostics)
    return out


def assert_reports(exc: pwsys.ModelError | pwsys.ParameterError, case: Case, file: str
                   ) -> list:
    diags = diagnostics(exc, file)
    hits = [(ln, msg) for ln, msg in diags if all(e in msg for e in case.expects)]
    assert hits, f"no diagnostic contains all of {case.expects}\n{exc}"
    assert any(ln in case.lines for ln, _ in hits), (
        f"expected line {' or '.join(map(str, case.lines))}, got {[ln for ln, _ in hits]}\n{exc}")
    return diags


@pytest.fixture(autouse=True)
def _in_tmp_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run every test in an empty directory, where an injection would leave its marker."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_subprocess(*argv: str, cwd: Path, timeout: float = SUBPROCESS_TIMEOUT,
                   preexec=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env, preexec_fn=preexec, check=False)


LOAD = "import sys, pwsys\ntry:\n    pwsys.load(sys.argv[1])\nexcept pwsys.ModelError as e:\n" \
       "    print(e, file=sys.stderr)\n    sys.exit(2)\n"
LOAD_ALL = ("import sys, pwsys\nfor path in sys.argv[1:]:\n    try:\n        pwsys.load(path)\n"
            "    except pwsys.ModelError:\n        print('refused', path)\n")


# ----------------------------------------------------------------- corpus sanity
def test_base_model_is_valid() -> None:
    model = pwsys.load(GOOD)
    run = pwsys.simulate(model, 1.0)
    assert run.completed and run.transitions


def test_corpus_is_complete_and_well_formed() -> None:
    assert REQUIRED_KINDS <= set(BY_NAME), sorted(REQUIRED_KINDS - set(BY_NAME))
    for c in CASES:
        assert c.expects and c.lines and c.kind, f"{c.path.name}: incomplete header"
        n = len(c.path.read_text(encoding="utf-8", errors="replace").splitlines())
        assert all(0 < ln <= n for ln in c.lines), c.path.name


# ----------------------------------------------------------------------- the corpus
@pytest.mark.parametrize("case", params())
def test_load_reports_the_problem(case: Case) -> None:
    """``load``: the expected diagnostic, the only one, quickly; ``loads`` of the same
    text names the file it is given."""
    exc, seconds = refusal(str(case.path))
    assert len(assert_reports(exc, case, str(case.path))) == 1, str(exc)
    assert seconds < 10, f"took {seconds:.1f} s"
    if case.name != "yaml_nul_character":  # (its NUL is not text)
        text = case.path.read_text(encoding="utf-8", errors="replace")
        exc, _ = refusal(case.path, text=text, file="model.yaml")
        assert_reports(exc, case, "model.yaml")


def test_a_relative_path_is_named_as_given(tmp_path: Path) -> None:
    case = BY_NAME["unknown_target"]
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.yaml").write_bytes(case.path.read_bytes())
    exc, _ = refusal("sub/m.yaml")
    assert str(exc).startswith("sub/m.yaml:54: ")


def check_output(rc: int, out: str, err: str, case: Case) -> None:
    """``pwsys check`` of a bad model: exit 2, stdout empty, ``FILE:LINE: message`` lines
    on stderr with the expected one, no traceback."""
    text = f"exit code {rc}\n--- stdout\n{out}\n--- stderr\n{err}"
    assert rc == 2 and out == "", text
    assert "Traceback" not in err, text
    pat = re.compile(DIAGNOSTIC.format(file=re.escape(str(case.path))))
    found = [pat.match(ln) for ln in err.splitlines()]
    assert found and all(found), text
    assert any(all(e in m[2] for e in case.expects) and m[1] and int(m[1]) in case.lines
               for m in found), text


CLI_CASES = ["yaml_syntax_error", "yaml_duplicate_mode", "unknown_target", "unreachable_mode",
             "priority_clash", "nonlinear_flow_product", "undefined_symbol", "misspelled_key",
             "missing_initial_mode", "input_not_harmonic_exp", "injection_import",
             "injection_lambda", "huge_exponent", "parameter_cycle", "parameter_nan",
             "parameter_not_positive", "parameter_below_min", "parameter_complex",
             "yaml_nul_character", "yaml_python_tag_scalar", "transition_into_nonlinear_mode"]


@pytest.mark.parametrize("case", params([BY_NAME[n] for n in CLI_CASES]))
def test_pwsys_check_reports_the_problem(capsys: pytest.CaptureFixture[str], case: Case,
                                         tmp_path: Path) -> None:
    from pwsys.cli import main

    capsys.readouterr()
    rc = main(["check", str(case.path)])
    out, err = capsys.readouterr()
    check_output(rc, out, err, case)
    assert not (tmp_path / MARKER).exists()


@pytest.mark.subprocess
def test_pwsys_check_in_a_subprocess(tmp_path: Path) -> None:
    case = BY_NAME["transition_into_nonlinear_mode"]
    res = run_subprocess("-m", "pwsys", "check", str(case.path), cwd=tmp_path)
    check_output(res.returncode, res.stdout, res.stderr, case)


# ------------------------------------------------------------------ injections
INJECTIONS = [c for c in CASES if MARKER in c.path.read_text(encoding="utf-8")
              or c.name.startswith("injection_")]


@pytest.mark.parametrize("case", params(INJECTIONS))
def test_injection_executes_nothing(tmp_path: Path, case: Case) -> None:
    """Never xfail: whatever else is wrong, nothing from the file may run."""
    refusal(str(case.path))
    text = case.path.read_text(encoding="utf-8")
    refusal(case.path, text=text)
    assert not (tmp_path / MARKER).exists(), f"{case.name}: the injection was executed"
    assert not list(tmp_path.iterdir()), list(tmp_path.iterdir())


@pytest.mark.subprocess
def test_injection_executes_nothing_in_subprocess(tmp_path: Path) -> None:
    names = ("injection_import", "injection_in_condition", "yaml_python_tag_sequence")
    res = run_subprocess("-c", LOAD_ALL, *(str(BY_NAME[n].path) for n in names), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout.splitlines() == [f"refused {BY_NAME[n].path}" for n in names]
    assert not (tmp_path / MARKER).exists()


# --------------------------------------------------------------- hostile sizes
@pytest.mark.parametrize("name", ["huge_exponent", "huge_exponent_symbolic",
                                  "expression_too_long", "expression_nested_too_deeply",
                                  "yaml_deep_nesting", "yaml_integer_too_long"])
def test_hostile_expression_is_refused_quickly(name: str) -> None:
    _, seconds = refusal(str(BY_NAME[name].path))
    assert seconds < 3, f"{name} took {seconds:.1f} s"


def file_level(exc: pwsys.ModelError, path: str, *expects: str) -> None:
    """One diagnostic, 'FILE: message' (or FILE:1:), containing ``expects``."""
    diags = diagnostics(exc, path)
    assert len(diags) == 1, str(exc)
    line, msg = diags[0]
    assert line in (None, 1), str(exc)
    for e in expects:
        assert e in msg, str(exc)


def test_file_that_does_not_exist(tmp_path: Path) -> None:
    path = str(tmp_path / "no_such_model.yaml")
    file_level(refusal(path)[0], path, "cannot read")


def test_directory_instead_of_file(tmp_path: Path) -> None:
    file_level(refusal(str(tmp_path))[0], str(tmp_path), "cannot read")


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "---\n"],
                         ids=["empty", "blank-lines", "comment-only", "empty-document"])
def test_empty_file(tmp_path: Path, text: str) -> None:
    path = tmp_path / "empty.yaml"
    path.write_text(text, encoding="utf-8")
    file_level(refusal(str(path))[0], str(path), "empty")
    file_level(refusal(path, text=text, file="t.yaml")[0], "t.yaml", "empty")


def test_file_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(GOOD.read_bytes().replace(b"distance slid", b"distance gliss\xe9"))
    file_level(refusal(str(path))[0], str(path), "UTF-8")


def test_5mb_file_is_refused_quickly(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    text = GOOD.read_text(encoding="utf-8")
    filler = "".join(f"# {i:08d} {'x' * 88}\n" for i in range(5 * 1024 * 1024 // 100))
    path.write_text(text + filler, encoding="utf-8")
    assert path.stat().st_size > 5_000_000
    exc, seconds = refusal(str(path))
    file_level(exc, str(path), "MB")
    assert seconds < 2, f"took {seconds:.1f} s"
    with pytest.raises(pwsys.ModelError, match="too large"):
        pwsys.loads(text + filler)


def test_100_mb_file_is_refused_before_reading(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as fh:  # sparse: 100 MB on paper, nothing on disk
        fh.truncate(100 * 2**20)
    exc, seconds = refusal(str(path))
    file_level(exc, str(path), "MB")
    assert seconds < 2


def _billion_laughs(path: Path) -> None:
    lines = ['lol0: &lol0 "lol"']
    for i in range(1, 10):
        refs = ", ".join([f"*lol{i - 1}"] * 10)
        lines.append(f"lol{i}: &lol{i} [{refs}]")
    lines.append("model: *lol9")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_alias_bomb_is_refused_in_bounded_time(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    _billion_laughs(path)  # 10**9 strings when expanded; the file is < 1 KB
    exc, seconds = refusal(str(path))
    file_level(exc, str(path), "alias")
    assert seconds < 10, f"took {seconds:.1f} s"


def _limit_memory() -> None:  # runs in the child before exec
    limit = 2 << 30  # 2 GiB of address space: pwsys with numba needs well under that
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


@pytest.mark.subprocess
def test_alias_bomb_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    _billion_laughs(path)
    res = run_subprocess("-c", LOAD, str(path), cwd=tmp_path, preexec=_limit_memory)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith(f"{path}") and "alias" in res.stderr


def test_alias_amplified_model_is_bounded(tmp_path: Path) -> None:
    text = GOOD.read_text(encoding="utf-8")
    old = "      - {to: stick, guard: v, direction: rising, reset: {v: 0}}\n"
    refs = ", ".join(["*T"] * 20_000)
    new = ("    transitions: [&T {to: stick, guard: v, direction: rising, reset: {v: 0}}, "
           + refs + "]\n")
    assert text.count("    transitions:\n" + old) == 1
    path = tmp_path / "amplified.yaml"
    path.write_text(text.replace("    transitions:\n" + old, new), encoding="utf-8")
    assert path.stat().st_size < 100_000
    start = time.monotonic()
    pwsys.load(GOOD)
    base = time.monotonic() - start
    start = time.monotonic()
    try:
        pwsys.load(path)
    except pwsys.ModelError as exc:
        assert "Traceback" not in str(exc)
    seconds = time.monotonic() - start
    # An unbounded expansion takes minutes; a bounded one a few normal loads.
    assert seconds < 10 * base + 5.0, (seconds, base)

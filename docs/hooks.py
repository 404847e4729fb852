"""MkDocs hooks: pages generated from the code and the repository at build time, so that
they cannot go stale (nothing is written into the checkout):

* the command line from pwsys's argparse parser, the model file schema from the JSON
  Schema the loader validates against (``reference/``);
* the bad-input gallery: ``pwsys check`` run, in this process, on every file of the
  corpus ``tests/bad_models/`` (``bad-input.md``);
* the validation report and the benchmarks: the latest stored results rendered where
  the pages hold ``<!-- pwsys:validation-report -->`` and ``<!-- pwsys:benchmarks -->``
  (see :func:`stored_results`; the page says so when nothing is stored);
* ``<!-- pwsys:include PATH -->`` in any page: the file ``PATH`` of the repository as a
  code block (the bundled driveline in the authoring guide, the example scripts).

``python docs/hooks.py store-results`` copies the results of the last local
``pwsys validate`` / ``pwsys bench`` run (``validation-report/``) into ``docs/results/``
(the copy the published site renders), with the date each was written.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import re
import shutil
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]
BAD_MODELS = ROOT / "tests" / "bad_models"
STORED = ROOT / "docs" / "results"              # committed copies, see store_results()
LOCAL = (ROOT / "validation-report", ROOT / "validation_out")  # where local runs write
FIGURES = "validation-figures"                  # site folder of a local run's figures


def on_files(files: Files, config: Any) -> Files:
    files.append(File.generated(config, "reference/cli.md", content=cli_page()))
    files.append(File.generated(config, "reference/model-schema.md", content=schema_page()))
    files.append(File.generated(config, "bad-input.md", content=gallery_page()))
    report = stored_results()["validation"]
    if report and report["figures"]:
        for png in report["figures"]:
            files.append(File.generated(config, f"{FIGURES}/{png.name}",
                                        abs_src_path=str(png)))
    return files


MARKER = re.compile(r"<!-- pwsys:(include|validation-report|benchmarks)\s*(\S*)\s*-->")


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    def replace(m: re.Match) -> str:
        kind, arg = m.group(1), m.group(2)
        if kind == "include":
            return include(arg)
        if kind == "validation-report":
            return validation_section()
        return benchmarks_section()

    return MARKER.sub(replace, markdown)


def include(path: str) -> str:
    """The repository's file ``path`` as a fenced code block (an error if it is missing)."""
    src = ROOT / path
    if not src.is_file():
        raise FileNotFoundError(f"<!-- pwsys:include {path} -->: no file {src}")
    lang = {".yaml": "yaml", ".yml": "yaml", ".py": "python"}.get(src.suffix, "text")
    return fenced(src.read_text(encoding="utf-8"), lang)


def fenced(text: str, lang: str = "text") -> str:
    """``text`` in a code fence longer than any run of backticks inside it."""
    runs = [len(r) for r in re.findall(r"`+", text)]
    fence = "`" * max(3, max(runs, default=0) + 1)
    return f"{fence}{lang}\n{text.rstrip()}\n{fence}"


# ----------------------------------------------------------------- command line
def cli_page() -> str:
    from pwsys.cli import build_parser

    parser = build_parser()
    lines = ["# Command line", "", "Generated from `pwsys --help` and every command's "
             "`--help`.", "", "```text", parser.format_help().rstrip(), "```", ""]
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, cmd in sub.choices.items():
        lines += [f"## pwsys {name}", "", _escape(cmd.description or _help_of(sub, name)), "",
                  "```text", cmd.format_usage().strip(), "```", "",
                  "| argument | meaning |", "|---|---|"]
        for action in cmd._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            flags = ", ".join(action.option_strings) or action.dest
            meta = action.metavar if action.metavar is not None else (
                "" if action.nargs == 0 else action.dest.upper())
            if isinstance(meta, tuple):
                meta = " ".join(meta)
            arg = f"`{flags}{(' ' + meta) if meta and action.option_strings else ''}`"
            text = (action.help or "").replace("%(default)s", str(action.default))
            if action.choices and not isinstance(action.choices, dict):
                text += " (one of: " + ", ".join(map(str, action.choices)) + ")"
            lines.append(f"| {arg} | {_escape(text)} |")
        lines.append("")
    return "\n".join(lines)


def _help_of(sub: argparse._SubParsersAction, name: str) -> str:
    for choice in sub._choices_actions:
        if choice.dest == name:
            return choice.help or ""
    return ""


def _escape(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


# ----------------------------------------------------------------- model schema
def schema_page() -> str:
    from pwsys.spec import schema

    doc = schema()
    defs = doc.get("$defs", {})
    lines = ["# Model file schema", "",
             "Generated from the JSON Schema every model file is validated against "
             "(`pwsys/spec/schema.json`); the guide is [Writing a model](../model-format.md).",
             "", _escape(doc.get("description", "")), "", "## Top level", "",
             "| key | required | what |", "|---|---|---|"]
    required = set(doc.get("required", []))
    for key, prop in doc.get("properties", {}).items():
        lines.append(f"| `{key}` | {'yes' if key in required else ''} | "
                     f"{_escape(_describe(prop, defs))} |")
    lines += ["", "## Definitions", ""]
    for name, d in defs.items():
        lines += [f"### {name}", "", _escape(_describe(d, defs)), ""]
        props = d.get("properties") or _entry_properties(d, defs)
        if props:
            lines += ["| key | what |", "|---|---|"]
            lines += [f"| `{k}` | {_escape(_describe(v, defs))} |" for k, v in props.items()]
            lines.append("")
    return "\n".join(lines)


def _entry_properties(d: dict, defs: dict) -> dict:
    extra = d.get("additionalProperties")
    if isinstance(extra, dict):
        for option in extra.get("oneOf", [extra]):
            if option.get("type") == "object" and option.get("properties"):
                return option["properties"]
    return {}


def _describe(d: Any, defs: dict) -> str:
    if not isinstance(d, dict):
        return ""
    if "$ref" in d:
        name = d["$ref"].rsplit("/", 1)[-1]
        own = d.get("description", "")
        return (own + " " if own else "") + f"see [{name}](#{name.lower()})"
    parts = [d.get("description", "")]
    if "type" in d:
        parts.append(f"type {json.dumps(d['type'])}")
    if "enum" in d:
        parts.append("one of " + ", ".join(f"`{v}`" for v in d["enum"]))
    if "oneOf" in d:
        parts.append("one of: " + "; ".join(_describe(o, defs) or json.dumps(o)
                                            for o in d["oneOf"]))
    for key in ("minimum", "maximum", "minLength", "maxProperties", "maxItems"):
        if key in d:
            parts.append(f"{key} {d[key]}")
    return ". ".join(p.rstrip(".") for p in parts if p)


# ----------------------------------------------------------------- bad-input gallery
GROUPS = (  # (section, file-name prefixes); the first that matches takes the file
    ("YAML: syntax, structure and tags", ("yaml_", "not_a_mapping")),
    ("Attempts to run code (nothing ever runs)", ("injection_",)),
    ("Keys and values the schema refuses", ("misspelled_", "missing_", "transition_missing_to",
                                            "wrong_direction", "priority_not_integer",
                                            "empty_states", "invalid_state_name")),
    ("Parameters", ("parameter_", "division_by_zero", "negative_zero_division")),
    ("Names and expressions", ("reserved_name", "duplicate_name", "definition_", "output_",
                               "undefined_symbol", "unknown_function", "wrong_arity",
                               "huge_exponent", "expression_", "empty_expression")),
    ("Inputs", ("input_",)),
    ("Flows, guards and resets", ("nonlinear_", "flow_", "time_in_flow", "cyclic_state",
                                  "guard_", "reset_")),
    ("Transitions", ("condition_", "constant_guard", "priority_clash")),
    ("The mode graph and the initial state", ("no_way_out", "unreachable_mode", "unknown_",
                                              "initial_", "transition_into")),
)


def check_file(path: Path) -> tuple[int, str]:
    """``pwsys check FILE`` in this process, as run from the repository root: the exit
    code and everything it prints (standard output, then standard error)."""
    from pwsys.cli import main

    rel = path.relative_to(ROOT).as_posix()
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(["check", str(path)])
        except SystemExit as exc:  # argparse's exits
            rc = exc.code if isinstance(exc.code, int) else 1
    return rc, (out.getvalue() + err.getvalue()).replace(str(path), rel)


def gallery_page() -> str:
    import time

    start = time.perf_counter()
    sections: dict[str, list[str]] = {title: [] for title, _ in GROUPS}
    sections["Other"] = []
    count = 0
    for path in sorted(BAD_MODELS.glob("*.yaml")):
        count += 1
        text = path.read_bytes().decode("utf-8", errors="replace")
        lines = text.splitlines()
        kind = next((ln.split(":", 1)[1].strip() for ln in lines[:8]
                     if ln.startswith("# kind:")), path.stem.replace("_", " "))
        rel = path.relative_to(ROOT).as_posix()
        rc, printed = check_file(path)
        named = sorted({int(n) for n in re.findall(rf"^{re.escape(rel)}:(\d+):", printed, re.M)})
        shown = [f"{n:>4} | {_visible(lines[n - 1])}" for n in named if 0 < n <= len(lines)]
        entry = [f"### {_md_escape(kind)}", "",
                 f"`{path.name}`" + (f", line{'s' * (len(named) > 1)} "
                                     f"{', '.join(map(str, named))}:" if shown else ":"), ""]
        if shown:
            entry += [fenced("\n".join(shown), "text"), ""]
        entry += [fenced(f"$ pwsys check {rel}\n{printed.rstrip()}\n$ echo $?\n{rc}",
                         "console"), ""]
        group = next((t for t, prefixes in GROUPS if path.name.startswith(prefixes)), "Other")
        sections[group] += entry
    seconds = time.perf_counter() - start
    head = ["# Bad-input gallery", "",
            f"Every file of the test corpus `tests/bad_models/` ({count} files, each a copy "
            "of one small valid model, `tests/good_models/block.yaml`, with one thing "
            "broken), what is wrong with it, the line the error names, and what "
            "`pwsys check` prints for it, run from the repository root. This page is "
            f"generated when the site is built: `pwsys check` ran on every file, in the "
            f"build's process, in {seconds:.1f} s. `tests/test_bad_models.py` checks the "
            "same corpus (the message, the line, exit code 2, nothing run).", "",
            "Every message is `FILE:LINE: what is wrong` (one line per problem, no "
            "traceback) and the exit code is 2; see [Robustness](robustness.md) for the "
            "rules and the runs that are bounded instead.", ""]
    body = []
    for title, entries in sections.items():
        if entries:
            body += [f"## {title}", "", *entries]
    return "\n".join(head + body)


def _visible(line: str, width: int = 110) -> str:
    """A file line as printable text: control characters escaped, cut to ``width``."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in line)
    if len(text) > width:
        text = text[:width] + f"... ({len(text) - width} more characters)"
    return text


def _md_escape(text: str) -> str:
    text = re.sub(r"([\\`*_{}\[\]()#+!])", r"\\\1", text)
    return text.replace("<", "&lt;").replace(">", "&gt;")


# ----------------------------------------------------------------- stored results
def on_config(config: Any) -> Any:
    stored_results.cache_clear()  # `mkdocs serve`: every build looks again
    return config


@functools.cache
def stored_results() -> dict[str, dict[str, Any] | None]:
    """The latest stored validation report and benchmark results, or None for each.

    Looked for where the commands write them in a checkout -- ``validation-report/``
    (``pwsys validate``, ``pwsys bench``) and ``validation_out/`` (``python -m
    validation``), ignored by git -- and in the committed copy ``docs/results/``
    (:func:`store_results`); of those present the most recently written is used."""
    return {"validation": _latest(_validation_candidates()),
            "bench": _latest(_bench_candidates())}


def _latest(candidates: list[dict[str, Any]]) -> dict[str, Any] | None:
    return max(candidates, key=lambda c: c["date"], default=None)


def _stored_dates() -> dict[str, Any]:
    try:
        return json.loads((STORED / "stored.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


STAMP = re.compile(r"\((\d{4}-\d\d-\d\d \d\d:\d\d) UTC; Python ([^,]+), ([^)]+)\)")


def _validation_candidates() -> list[dict[str, Any]]:
    found = []
    for path, local in [(d / "report.md", True) for d in LOCAL] + [
            (STORED / "validation-report.md", False)]:
        if not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        stamp = STAMP.search(text)
        if not stamp:
            continue
        figures = sorted({path.parent / f for f in re.findall(r"\]\(([\w.-]+\.png)\)", text)
                          if (path.parent / f).is_file()}) if local else []
        found.append({"path": path, "text": text, "local": local, "figures": figures,
                      "date": datetime.strptime(stamp.group(1), "%Y-%m-%d %H:%M")
                      .replace(tzinfo=UTC),
                      "python": stamp.group(2), "arch": stamp.group(3)})
    return found


def _bench_candidates() -> list[dict[str, Any]]:
    found = []
    for path, local in [(LOCAL[0] / "bench.json", True), (STORED / "bench.json", False)]:
        if not path.is_file():
            continue
        if local:
            date = datetime.fromtimestamp(path.stat().st_mtime, UTC)
        else:
            written = _stored_dates().get("bench.json", {}).get("written")
            date = (datetime.fromisoformat(written) if written else
                    datetime.fromtimestamp(path.stat().st_mtime, UTC))
        found.append({"path": path, "local": local, "date": date,
                      "report": json.loads(path.read_text(encoding="utf-8"))})
    return found


def _source(c: dict[str, Any]) -> str:
    rel = c["path"].relative_to(ROOT).as_posix()
    return (f"`{rel}` (a local run in this checkout)" if c["local"]
            else f"`{rel}` (the copy stored in the repository)")


def validation_section() -> str:
    c = stored_results()["validation"]
    if c is None:
        return ("!!! note \"No stored validation report\"\n\n"
                "    This site was built without a validation report: none in "
                "`validation-report/` or `docs/results/`. Run `pwsys validate` from the "
                "repository root (a few minutes) and build the site again.")
    lines = c["text"].splitlines()
    summary = next(ln for ln in lines if ln.startswith("Total time "))
    checks = _table(lines, "| case | figure | metric |")
    cases = _table(lines, "| case | what it checks |")
    deviations = [ln for ln in lines if ln.startswith("* `")]
    if c["figures"]:
        checks = [re.sub(r"\]\(([\w.-]+\.png)\)", rf"]({FIGURES}/\1)", ln) for ln in checks]
    else:
        checks = [re.sub(r"\[([\w.-]+\.png)\]\(\1\)", r"`\1`", ln) for ln in checks]
    out = [f"*The report of a run of `pwsys validate`, written "
           f"{c['date']:%Y-%m-%d %H:%M} UTC on {c['arch']} with Python {c['python']}, read "
           f"from {_source(c)} when this page was built.*", "", summary, "", *cases, ""]
    if deviations:
        out += ["The documented deviations of that run (claims of the paper the model "
                "does not bear out as read here; they do not fail the suite):", "",
                *deviations, ""]
    out += ['<details markdown="1"><summary>Every check of that run'
            + (" (the figures link to the run's PNG files)" if c["figures"] else
               " (the figures are written next to the report by the run; not stored)")
            + "</summary>", "", *checks, "", "</details>"]
    return "\n".join(out)


def _table(lines: list[str], header: str) -> list[str]:
    start = next((i for i, ln in enumerate(lines) if ln.startswith(header)), None)
    if start is None:
        return []
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")),
               len(lines))
    return lines[start:end]


def benchmarks_section() -> str:
    c = stored_results()["bench"]
    if c is None:
        return ("!!! note \"No stored benchmark results\"\n\n"
                "    This site was built without benchmark results: none in "
                "`validation-report/bench.json` or `docs/results/bench.json`. Run "
                "`pwsys bench` from the repository root (about 3 min) and build the site "
                "again.")
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from validation.benchmarks.report import render

    return (f"*The results of a run of `{c['report']['command']}`, written "
            f"{c['date']:%Y-%m-%d %H:%M} UTC, read from {_source(c)} when this page was "
            f"built.*\n\n" + render(c["report"]))


def store_results(source: Path) -> list[str]:
    """Copy ``report.md`` and ``bench.json`` of a local run (``source``) into
    ``docs/results/`` with the time each was written (``stored.json``); the names copied."""
    STORED.mkdir(exist_ok=True)
    dates = _stored_dates()
    copied = []
    for name, target in (("report.md", "validation-report.md"), ("bench.json", "bench.json")):
        src = source / name
        if src.is_file():
            shutil.copyfile(src, STORED / target)
            dates[target] = {"from": (src.relative_to(ROOT).as_posix()
                                      if src.is_relative_to(ROOT) else str(src)),
                             "written": datetime.fromtimestamp(src.stat().st_mtime, UTC)
                             .isoformat(timespec="seconds")}
            copied.append(target)
    (STORED / "stored.json").write_text(json.dumps(dates, indent=1) + "\n", encoding="utf-8")
    return copied


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python docs/hooks.py",
                                 description="Store the results of the last local validation "
                                             "and benchmark runs for the documentation.")
    ap.add_argument("command", choices=["store-results"])
    ap.add_argument("--from", dest="source", default=str(LOCAL[0]), metavar="DIR",
                    help="where the run wrote report.md and bench.json (default "
                         "validation-report/)")
    args = ap.parse_args()
    names = store_results(Path(args.source).resolve())
    print(f"stored in docs/results/: {', '.join(names) or 'nothing (no results found)'}")

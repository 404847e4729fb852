"""MkDocs hooks: the reference pages generated from the code at build time (nothing is
written into the checkout): the command line from pwsys's argparse parser, the model
file schema from the JSON Schema the loader validates against."""

from __future__ import annotations

import argparse
import json
from typing import Any

from mkdocs.structure.files import File, Files


def on_files(files: Files, config: Any) -> Files:
    files.append(File.generated(config, "reference/cli.md", content=cli_page()))
    files.append(File.generated(config, "reference/model-schema.md", content=schema_page()))
    return files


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

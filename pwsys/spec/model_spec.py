"""The model as written: plain dataclasses with source lines.

:func:`build_spec` checks a parsed document against the shipped JSON Schema
(``schema.json``) and turns it into a :class:`ModelSpec`. Nothing here knows
about sympy or numbers beyond what the file says.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from typing import Any

import jsonschema

from ..errors import ModelError
from .loader import Document

MAX_TRANSITIONS = 2000


@dataclass(frozen=True)
class Src:
    """A raw value from the file (expression text or number) and its line."""

    raw: Any
    line: int | None


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    value: Src
    unit: str = ""
    description: str = ""
    positive: bool = False
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class StateSpec:
    name: str
    line: int | None
    unit: str = ""
    description: str = ""
    cyclic: bool = False


@dataclass(frozen=True)
class InputSpec:
    name: str
    value: Src
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class TransitionSpec:
    source: str
    target: str
    index: int
    line: int | None
    target_line: int | None
    guard: Src
    direction: str = "either"
    condition: Src | None = None
    reset: dict[str, Src] = field(default_factory=dict)
    priority: int | None = None
    priority_line: int | None = None
    label: str | None = None
    rank: int | None = None  # composed models: the candidate's preference class
    condition_text: str | None = None  # composed models: the condition in words

    @property
    def name(self) -> str:
        return self.label or f"{self.source}->{self.target}"


@dataclass(frozen=True)
class ModeSpec:
    name: str
    line: int | None
    description: str = ""
    terminal: bool = False
    nonlinear: bool = False
    definitions: dict[str, Src] = field(default_factory=dict)
    flow: dict[str, Src] = field(default_factory=dict)
    outputs: dict[str, Src] = field(default_factory=dict)
    transitions: list[TransitionSpec] = field(default_factory=list)
    # A composed model's combination a run has not reached yet: a name only, its
    # equations and transitions generated when a run enters it.
    unexplored: bool = False


@dataclass(frozen=True)
class ModelSpec:
    """Everything a model file declares, in file order."""

    file: str
    name: str
    description: str
    parameters: dict[str, ParameterSpec]
    states: dict[str, StateSpec]
    inputs: dict[str, InputSpec]
    definitions: dict[str, Src]
    flow: dict[str, Src]
    outputs: dict[str, Src]
    modes: dict[str, ModeSpec]
    initial_mode: Src
    initial_time: float
    initial_state: dict[str, Src]
    doc: Document
    solver: dict[str, Any] = field(default_factory=dict)
    output_units: dict[str, str] = field(default_factory=dict)  # where declared
    output_descriptions: dict[str, str] = field(default_factory=dict)
    # Composed models: each element's mode in every mode, in mode order.
    regions: tuple[tuple[str, tuple[str, ...]], ...] = ()
    # Composed models: (a condition on the parameters, why a set breaking it is refused):
    # the initial combination was derived for the default parameters.
    initial_checks: tuple[tuple[Any, str], ...] = ()
    element_modes: tuple[tuple[str, ...], ...] = ()  # composed: each element's modes
    # Composed models: what generates the combinations not explored yet
    # (:class:`pwsys.spec.compose.Composition`).
    composition: Any = field(default=None, compare=False, repr=False)


@cache
def schema() -> dict[str, Any]:
    """The JSON Schema of the model format, as shipped in the package."""
    text = resources.files("pwsys.spec").joinpath("schema.json").read_text("utf-8")
    return json.loads(text)


def build_spec(doc: Document) -> ModelSpec:
    """Validate ``doc`` against the schema and build the :class:`ModelSpec`."""
    _check_schema(doc)
    d = doc.data
    ln = doc.line

    def src(path: tuple[Any, ...], raw: Any) -> Src:
        return Src(raw, ln(path))

    params = {}
    for name, val in (d.get("parameters") or {}).items():
        p = ("parameters", name)
        if isinstance(val, dict):
            params[name] = ParameterSpec(
                name, src(p + ("value",), val["value"]), val.get("unit", ""),
                val.get("description", ""), bool(val.get("positive", False)),
                val.get("min"), val.get("max"))
        else:
            params[name] = ParameterSpec(name, src(p, val))
    states = {}
    for name, val in (d.get("states") or {}).items():
        val = val or {}
        states[name] = StateSpec(name, ln(("states", name)), val.get("unit", ""),
                                 val.get("description", ""), bool(val.get("cyclic", False)))
    inputs = {}
    for name, val in (d.get("inputs") or {}).items():
        p = ("inputs", name)
        if isinstance(val, dict):
            inputs[name] = InputSpec(name, src(p + ("value",), val["value"]),
                                     val.get("unit", ""), val.get("description", ""))
        else:
            inputs[name] = InputSpec(name, src(p, val))

    def mapping(path: tuple[Any, ...], value: dict[str, Any] | None) -> dict[str, Src]:
        return {k: src(path + (k,), v) for k, v in (value or {}).items()}

    outputs: dict[str, Src] = {}
    output_units: dict[str, str] = {}
    output_descriptions: dict[str, str] = {}
    for name, val in (d.get("outputs") or {}).items():
        p = ("outputs", name)
        if isinstance(val, dict):  # {value, unit, description}
            outputs[name] = src(p + ("value",), val["value"])
            if val.get("unit"):
                output_units[name] = val["unit"]
            if val.get("description"):
                output_descriptions[name] = val["description"]
        else:
            outputs[name] = src(p, val)

    modes = {}
    for mname, m in (d.get("modes") or {}).items():
        mp = ("modes", mname)
        m = m or {}
        transitions = []
        for i, tr in enumerate(m.get("transitions") or []):
            tp = mp + ("transitions", i)
            transitions.append(TransitionSpec(
                source=mname, target=tr["to"], index=i, line=ln(tp),
                target_line=ln(tp + ("to",)), guard=src(tp + ("guard",), tr["guard"]),
                direction=tr.get("direction", "either"),
                condition=src(tp + ("condition",), tr["condition"]) if "condition" in tr
                else None,
                reset=mapping(tp + ("reset",), tr.get("reset")),
                priority=tr.get("priority"), priority_line=ln(tp + ("priority",)),
                label=tr.get("name")))
        modes[mname] = ModeSpec(
            name=mname, line=ln(mp), description=m.get("description", ""),
            terminal=bool(m.get("terminal", False)),
            nonlinear=bool(m.get("nonlinear", False)),
            definitions=mapping(mp + ("definitions",), m.get("definitions")),
            flow=mapping(mp + ("flow",), m.get("flow")),
            outputs=mapping(mp + ("outputs",), m.get("outputs")),
            transitions=transitions)
    total = sum(len(m.transitions) for m in modes.values())
    if total > MAX_TRANSITIONS:
        raise ModelError(doc.error(("modes",), f"the model has {total} transitions (limit "
                                              f"{MAX_TRANSITIONS})"))
    init = d.get("initial") or {}
    t0 = float(init.get("time", 0.0))
    if not math.isfinite(t0):
        raise ModelError(doc.error(("initial", "time"), f"initial time {t0} is not finite"))
    composed = "elements" in d or "network" in d
    _check_parts(doc, composed)
    spec = ModelSpec(
        file=doc.file, name=d["model"], description=d.get("description", ""),
        parameters=params, states=states, inputs=inputs,
        definitions=mapping(("definitions",), d.get("definitions")),
        flow=mapping(("flow",), d.get("flow")),
        outputs=outputs, output_units=output_units,
        output_descriptions=output_descriptions, modes=modes,
        initial_mode=src(("initial", "mode"), init.get("mode")),
        initial_time=t0,
        initial_state=mapping(("initial", "state"), init.get("state")),
        doc=doc, solver=dict(d.get("solver") or {}))
    return _composed(spec, doc) if composed else spec


def _check_parts(doc: Document, composed: bool) -> None:
    """The keys a hand-written model needs, or that a composed one must leave out."""
    d = doc.data
    if composed:
        for key in ("modes",) + (("states",) if "network" in d else ()):
            if key in d:
                what = "'network'" if key == "states" else "'elements' or 'network'"
                raise ModelError(doc.error((key,), f"a model with {what} does not write its "
                                                   f"{key} by hand (they are generated)"))
        if "initial" in d and "mode" in d["initial"]:
            raise ModelError(doc.error(("initial", "mode"), "a composed model gives its "
                                       "elements' initial modes in 'initial/modes' (or none)"))
        if "network" in d:
            for name, val in (d.get("elements") or {}).items():
                if val.get("type") != "schedule":
                    raise ModelError(doc.error(("elements", name), (
                        f"element {name}: a network declares its clutches and backlash "
                        "itself; beside a network, 'elements' holds schedules only")))
        return
    for key in ("states", "modes", "initial"):
        if key not in d:
            raise ModelError(doc.error((), f"top level: '{key}' is required (or compose the "
                                           "modes from 'elements' or a 'network')"))
    if "mode" not in d["initial"]:
        raise ModelError(doc.error(("initial",), "initial: 'mode' is required"))


def _composed(spec: ModelSpec, doc: Document) -> ModelSpec:
    from .compose import ElementSpec, compose
    from .network import network_model

    d = doc.data
    elements = []
    if "network" in d:
        names = list(spec.parameters) + list(spec.inputs) + list(spec.definitions) + list(
            d.get("elements") or {})
        net = network_model(doc, names)
        spec = replace(
            spec, states=net.states, flow={**net.flow, **spec.flow},
            outputs={**net.outputs, **spec.outputs},
            output_units={**net.output_units, **spec.output_units},
            initial_state={**net.initial_state, **spec.initial_state})
        elements = net.elements
    for name, val in (d.get("elements") or {}).items():
        p = ("elements", name)
        fields = {k: Src(v, doc.line(p + (k,))) for k, v in val.items()
                  if k not in ("type", "description")}
        missing = [k for k in _ELEMENT_KEYS[val["type"]][0] if k not in fields]
        if missing:
            raise ModelError(doc.error(p, f"element {name}: a {val['type']} needs "
                                          f"{', '.join(repr(k) for k in missing)}"))
        extra = [k for k in fields if k not in _ELEMENT_KEYS[val["type"]][0]
                 + _ELEMENT_KEYS[val["type"]][1]]
        if extra:
            raise ModelError(doc.error(p + (extra[0],), f"element {name}: a {val['type']} has "
                                                        f"no '{extra[0]}'"))
        elements.append(ElementSpec(name, val["type"], doc.line(p), fields))
    init = d.get("initial") or {}
    modes = {k: Src(v, doc.line(("initial", "modes", k)))
             for k, v in (init.get("modes") or {}).items()}
    return compose(spec, elements, modes)


# Per element type: the keys it needs and the keys it may have.
_ELEMENT_KEYS = {
    "clutch": (["slip", "torque"], ["kinetic", "static", "normal", "mu", "cgeo", "peak"]),
    "backlash": (["angle", "torque", "stiffness", "backlash"], ["damping", "speed"]),
    "impact": (["angle", "speed", "torque", "restitution"], ["upper", "lower"]),
    "schedule": (["times", "values"], []),
}


def _check_schema(doc: Document) -> None:
    if doc.data is None:
        raise ModelError(doc.error((), "the file holds no model (it is empty)"))
    if not isinstance(doc.data, dict):
        raise ModelError(doc.error((), "a model file must be a mapping with keys "
                                       "'model', 'states', 'modes', 'initial', ..."))
    validator = jsonschema.Draft202012Validator(schema())
    errors = sorted(validator.iter_errors(doc.data), key=lambda e: list(map(str, e.path)))
    if errors:
        diags = []
        seen = set()
        for err in errors:
            diag = doc.error(_error_path(err), _explain(err))
            if diag not in seen:
                seen.add(diag)
                diags.append(diag)
        raise ModelError(diags[:20])


def _error_path(err: jsonschema.ValidationError) -> tuple[Any, ...]:
    """Where to point: the offending key itself when the error is about a key."""
    path = tuple(err.absolute_path)
    leaf = _leaf(err)
    if leaf.validator == "additionalProperties" and isinstance(leaf.instance, dict):
        allowed = (leaf.schema.get("properties") or {}).keys()
        extra = [k for k in leaf.instance if k not in allowed]
        if extra:
            return tuple(leaf.absolute_path) + (extra[0],)
    if "propertyNames" in leaf.absolute_schema_path and isinstance(leaf.instance, str):
        return tuple(leaf.absolute_path) + (leaf.instance,)
    return tuple(leaf.absolute_path) if len(leaf.absolute_path) >= len(path) else path


def _leaf(err: jsonschema.ValidationError) -> jsonschema.ValidationError:
    """The most specific error under a oneOf: the alternative that matches the value's shape."""
    while err.validator == "oneOf" and err.context:
        specific = [e for e in err.context if e.validator not in ("type", "oneOf")]
        if not specific:
            return err
        err = max(specific, key=lambda e: len(list(e.absolute_path)))
    return err


def _where(err: jsonschema.ValidationError) -> str:
    path = [str(p) for p in err.absolute_path]
    return "/".join(path) if path else "top level"


def _explain(err: jsonschema.ValidationError) -> str:
    """One readable line for a schema violation, with a did-you-mean hint."""
    where = _where(err)
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        allowed = list((err.schema.get("properties") or {}).keys())
        extra = [k for k in err.instance if k not in allowed]
        hints = []
        for k in extra:
            close = difflib.get_close_matches(k, allowed, n=1)
            hints.append(f"'{k}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
        return (f"unknown key {', '.join(hints)} in {where}; allowed: {', '.join(allowed)}")
    if err.validator == "required":
        return f"{where}: {err.message.replace('is a required property', 'is required')}"
    if err.validator == "enum":
        opts = ", ".join(map(str, err.validator_value))
        close = difflib.get_close_matches(str(err.instance), list(map(str, err.validator_value)),
                                          n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return f"{where}: '{err.instance}' is not one of {opts}{hint}"
    if err.validator == "pattern":
        return f"{where}: '{err.instance}' is not a valid name (letters, digits, _)"
    if err.validator == "oneOf":
        leaf = _leaf(err)
        if leaf is not err:
            return _explain(leaf)
        kinds = {"dict": "a mapping", "list": "a list", "bool": "a boolean",
                 "NoneType": "nothing"}
        got = kinds.get(type(err.instance).__name__, type(err.instance).__name__)
        return f"{where}: expected a number, an expression or a mapping with 'value', got {got}"
    if err.validator == "type":
        expected = err.validator_value
        return f"{where}: expected {expected}, got {type(err.instance).__name__}"
    if err.validator == "minProperties":
        return f"{where}: must not be empty"
    return f"{where}: {err.message}"

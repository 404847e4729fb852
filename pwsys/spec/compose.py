"""Switching elements composed into one mode graph (parallel regions).

A model may declare ``elements`` instead of writing its modes by hand: friction
clutches and brakes (free, forward, stuck, backward), backlash (contact on
either flank, free flight) and schedules (a value that steps at given times).
Each element is a small mode machine; the model's modes are the combinations
of the elements' modes reachable from the initial one, generated here, with
their equations, guards, conditions and resets, into the same
:class:`~pwsys.spec.model_spec.ModeSpec` a hand-written model has: both compile
to the same numeric model.

* **Stick torques are derived.** A stuck element holds its slip speed at zero;
  the torque it carries is the multiplier that keeps it there, solved from the
  flow jointly for all the elements stuck in a combination (one linear system
  per combination, symbolic), then written with the stuck slip speeds at zero.
* **Consistent combinations at events.** When an element's guard fires, the
  combinations the motion may continue in are the element's next modes, with
  every other stuck element staying stuck or (one of them) breaking loose, the
  elements whose event is the same guard (a symmetric design) changing with it, and
  every clutch whose normal force a schedule switched taking any of its modes.
  Each is a transition on the event's guard, tried in order (fewest changes
  first, sticking before slipping), whose condition is its consistency: every
  stuck torque within its static limit, every newly slipping element
  accelerating in its slip direction, every engaged element pressed (normal
  force above zero), every free one not.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import sympy as sp

from ..core.numeric import combination_of
from ..errors import Diagnostic, ModelError
from .expressions import ExpressionError, parse, symbol
from .model_spec import ModelSpec, ModeSpec, Src, StateSpec, TransitionSpec

MAX_COMBINATIONS = 2500  # reachable combinations (8 inertias, 7 clutches in a chain: 2187)

CLUTCH_MODES = ("free", "forward", "stuck", "backward")
BACKLASH_MODES = ("contact_neg", "free", "contact_pos")
CLOCK = "clock"  # the time as a state, for the guards of schedules


@dataclass(frozen=True)
class ElementSpec:
    """A switching element as declared: its kind, line and fields (raw, with lines)."""

    name: str
    kind: str  # "clutch", "backlash", "impact" or "schedule"
    line: int | None
    fields: dict[str, Src] = field(default_factory=dict)

    def modes(self) -> tuple[str, ...]:
        if self.kind == "clutch":
            return CLUTCH_MODES if "normal" in self.fields else CLUTCH_MODES[1:]
        if self.kind == "backlash":
            return BACKLASH_MODES
        if self.kind == "impact":
            return ("free",)
        return tuple(f"phase{k}" for k in range(len(self.fields["values"].raw)))


def compose(spec: ModelSpec, elements: list[ElementSpec],
            initial_modes: dict[str, Src]) -> ModelSpec:
    """The model with the combinations of its elements' modes as its modes, generated
    lazily: the initial one at once, every other one when a run first reaches it
    (``spec.composition.explore``; its stub until then has a name only).

    Raises
    ------
    ModelError
        On elements that name unknown states, negative friction, or stuck elements
        of the initial combination whose torques are not determined; each with
        ``FILE:LINE`` (a combination generated later raises it then).
    """
    return _Composer(spec, elements, initial_modes).run()


class _Composer:
    def __init__(self, spec: ModelSpec, elements: list[ElementSpec],
                 initial_modes: dict[str, Src]):
        self.file = spec.file
        self.elements = elements
        self.initial_modes = initial_modes
        self.errors: list[Diagnostic] = []
        if any(e.kind == "schedule" for e in elements) and CLOCK not in spec.states:
            spec = replace(
                spec, states={**spec.states, CLOCK: StateSpec(
                    CLOCK, elements[0].line, "s", "the time (for the schedules' guards)")},
                flow={**spec.flow, CLOCK: Src(1, elements[0].line)},
                initial_state={**spec.initial_state, CLOCK: Src(spec.initial_time, None)})
        self.spec = spec
        self.params = list(spec.parameters)
        self.states = list(spec.states)
        self.inputs = list(spec.inputs)
        self.symbols = {e.name: symbol(self._own_name(e)) for e in elements}
        self.names = (self.params + self.states + self.inputs + list(spec.definitions)
                      + [s.name for s in self.symbols.values()])
        self.xs = {symbol(s) for s in self.states}
        self.us = {symbol(u) for u in self.inputs}
        self.defaults = self._default_parameters()
        # The parameters with their declared signs, to decide what holds for all values.
        self.signed = {}
        for name, ps in spec.parameters.items():
            if ps.positive or (ps.min is not None and ps.min > 0):
                self.signed[symbol(name)] = sp.Symbol(name, positive=True)
            elif ps.min is not None and ps.min >= 0:
                self.signed[symbol(name)] = sp.Symbol(name, nonnegative=True)
        self.pieces: dict[tuple[Any, ...], tuple[Any, ...] | None] = {}
        self.cache: dict[tuple[str, ...], dict[str, Any]] = {}  # combination -> equations

    # -- reading
    def fail(self, line: int | None, message: str) -> None:
        self.errors.append(Diagnostic(self.file, line, message))

    def _own_name(self, e: ElementSpec) -> str:
        return e.name if e.kind == "schedule" else str(e.fields["torque"].raw)

    def parse(self, src: Src, what: str, boolean: bool = False) -> Any:
        try:
            return parse(src.raw, self.names, boolean=boolean).xreplace(self.definitions)
        except ExpressionError as exc:
            self.fail(src.line, f"{what}: {exc}")
            return sp.Integer(0)

    def _default_parameters(self) -> dict[sp.Symbol, float]:
        values: dict[sp.Symbol, Any] = {}
        pending = dict(self.spec.parameters)
        for _ in range(len(pending) + 1):
            for name, p in list(pending.items()):
                try:
                    e = parse(p.value.raw, self.params).xreplace(values)
                except ExpressionError:
                    pending.pop(name)
                    continue
                if not e.free_symbols:
                    values[symbol(name)] = e
                    pending.pop(name)
        return {k: float(v) for k, v in values.items()}

    def tidy(self, e: Any) -> Any:
        """``e`` as a sum over the states and inputs with simplified coefficients (the
        form a person writes: ``I2/(I1 + I2)*Te``, not ``Te/(-I1/I2 - 1)``)."""
        e = sp.expand(e)
        gens = sorted(e.free_symbols & (self.xs | self.us), key=lambda v: v.name)
        poly = sp.collect(e, gens, evaluate=False)
        return sp.Add(*[sp.factor(sp.cancel(c)) * g for g, c in poly.items()])

    def solve_linear(self, A: Any, rhs: list[Any]) -> list[Any]:
        """``A^-1 rhs`` (``A`` of parameters alone, ``rhs`` linear in the states and
        inputs) as :meth:`tidy` writes it, coefficient by coefficient: solving with the
        whole right-hand sides makes expressions that grow with the stuck elements."""
        inv = A.inv()
        parts = [sp.collect(sp.expand(r), sorted(
            sp.expand(r).free_symbols & (self.xs | self.us), key=lambda v: v.name),
            evaluate=False) for r in rhs]
        gens = sorted({g for d in parts for g in d}, key=str)
        out = []
        for k in range(len(rhs)):
            terms = []
            for g in gens:
                c = sp.Add(*[inv[k, i] * d[g] for i, d in enumerate(parts) if g in d])
                terms.append((sp.factor(sp.cancel(c)) if c.free_symbols else c) * g)
            out.append(sp.Add(*terms))
        return out

    def value(self, e: Any) -> float | None:
        """``e`` (parameters only) for the default parameters, or None."""
        try:  # numbers as they are; expressions already parsed (never text)
            v = float(e.xreplace(self.defaults) if isinstance(e, sp.Basic) else e)
        except (TypeError, ValueError):
            return None
        return v if math.isfinite(v) else None

    def read(self) -> None:
        s = self.spec
        self.definitions: dict[sp.Symbol, Any] = {}
        raw = {symbol(k): v for k, v in s.definitions.items()}
        for _ in range(len(raw) + 1):  # expand definitions of definitions
            done = True
            for k, src in raw.items():
                try:
                    e = parse(src.raw, self.names).xreplace(self.definitions)
                except ExpressionError as exc:
                    self.fail(src.line, f"definition {k}: {exc}")
                    e = sp.Integer(0)
                if self.definitions.get(k) != e:
                    self.definitions[k] = e
                    done = False
            if done:
                break
        self.flow = {}
        for x in self.states:
            src = s.flow.get(x)
            if src is None:
                self.fail(s.states[x].line, f"no flow for state '{x}' (a model with elements "
                                            "gives every state's flow in 'flow')")
                continue
            self.flow[symbol(x)] = self.parse(src, f"flow of {x}")
        self.parts: dict[str, dict[str, Any]] = {}
        taken: dict[str, str] = {}
        for e in self.elements:
            own = self._own_name(e)
            if own in taken:
                self.fail(e.line, f"{e.kind} {e.name}: the name '{own}' is also element "
                                  f"{taken[own]}'s")
            if own in self.params + self.states + self.inputs + list(s.definitions):
                self.fail(e.line, f"{e.kind} {e.name}: '{own}' is already a parameter, state, "
                                  "input or definition (the element defines it)")
            taken[own] = e.name
            self.parts[e.name] = getattr(self, f"_read_{e.kind}")(e)

    def _state(self, e: ElementSpec, key: str) -> sp.Symbol:
        src = e.fields[key]
        name = str(src.raw).strip()
        if name not in self.states:
            what = "speed" if key in ("slip", "speed") else "angle"
            self.fail(src.line, f"{e.kind} {e.name}: {key} '{name}' is not a state (give the "
                                f"state that holds its relative {what}; states: "
                                f"{', '.join(self.states)})")
            return sp.Symbol("_unknown", real=True)
        return symbol(name)

    def _read_clutch(self, e: ElementSpec) -> dict[str, Any]:
        f = e.fields
        part: dict[str, Any] = {"slip": self._state(e, "slip")}
        normal = self.parse(f["normal"], f"{e.kind} {e.name}, normal") if "normal" in f else None
        if "kinetic" in f:
            kinetic = self.parse(f["kinetic"], f"{e.kind} {e.name}, kinetic")
        elif "mu" in f and normal is not None:
            mu = self.parse(f["mu"], f"{e.kind} {e.name}, mu")
            cgeo = self.parse(f["cgeo"], f"{e.kind} {e.name}, cgeo") if "cgeo" in f else 1
            kinetic = mu * cgeo * normal
        else:
            self.fail(e.line, f"{e.kind} {e.name}: a clutch needs its kinetic friction torque "
                              "('kinetic'), or a normal force with a friction coefficient "
                              "('normal' and 'mu')")
            kinetic = sp.Integer(0)
        if "static" in f:
            static = self.parse(f["static"], f"{e.kind} {e.name}, static")
        else:
            peak = self.parse(f["peak"], f"{e.kind} {e.name}, peak") if "peak" in f else 1
            static = peak * kinetic
        for key, expr in (("kinetic", kinetic), ("static", static))[: 2 if "static" in f else 1]:
            v = self.value(expr.xreplace(self._schedule_ones())) if not (
                expr.free_symbols & (self.xs | self.us)) else None
            if v is not None and v < 0:
                self.fail(f[key].line if key in f else e.line,
                          f"{e.kind} {e.name}: the {key} friction torque is negative "
                          f"({v:g} for the default parameters); friction torques are limits, "
                          "at least zero")
        if "static" in f and "kinetic" in f:
            vs, vk = self.value(static), self.value(kinetic)
            if vs is not None and vk is not None and vs < vk:
                self.fail(f["static"].line, f"{e.kind} {e.name}: the static friction torque "
                          f"({vs:g}) is below the kinetic one ({vk:g})")
        part.update(kinetic=kinetic, static=static, normal=normal)
        return part

    def _schedule_ones(self) -> dict[sp.Symbol, Any]:
        return {self.symbols[e.name]: 1 for e in self.elements if e.kind == "schedule"}

    def _read_backlash(self, e: ElementSpec) -> dict[str, Any]:
        f = e.fields
        part = {"angle": self._state(e, "angle"),
                "stiffness": self.parse(f["stiffness"], f"{e.kind} {e.name}, stiffness"),
                "half": self.parse(f["backlash"], f"{e.kind} {e.name}, backlash") / 2,
                "damping": sp.Integer(0), "speed": sp.Integer(0)}
        if "damping" in f:
            part["damping"] = self.parse(f["damping"], f"{e.kind} {e.name}, damping")
            if "speed" not in f:
                self.fail(f["damping"].line, f"{e.kind} {e.name}: damping needs the state of "
                                             "the relative speed ('speed')")
            else:
                part["speed"] = self._state(e, "speed")
        v = self.value(part["half"])
        if v is not None and v < 0:
            self.fail(f["backlash"].line, f"{e.kind} {e.name}: the backlash is negative "
                                          f"({2 * v:g} for the default parameters)")
        return part

    def _read_impact(self, e: ElementSpec) -> dict[str, Any]:
        f = e.fields
        part: dict[str, Any] = {"angle": self._state(e, "angle"), "speed": self._state(e, "speed"),
                                "restitution": self.parse(f["restitution"],
                                                          f"{e.kind} {e.name}, restitution")}
        for side in ("upper", "lower"):
            part[side] = self.parse(f[side], f"{e.kind} {e.name}, {side}") if side in f else None
        if part["upper"] is None and part["lower"] is None:
            self.fail(e.line, f"{e.kind} {e.name}: an impact needs a stop: 'upper' (reached "
                              "by the angle rising) or 'lower' (falling), or both")
        v = self.value(part["restitution"])
        if v is not None and not 0 < v <= 1:
            self.fail(f["restitution"].line, f"{e.kind} {e.name}: the restitution is {v:g} for "
                      "the default parameters; it must be in (0, 1] (0 would leave the body "
                      "at rest on the stop, a motion an impact element does not describe)")
        return part

    def _read_schedule(self, e: ElementSpec) -> dict[str, Any]:
        f = e.fields
        times, values = f["times"].raw, f["values"].raw
        if len(values) != len(times) + 1:
            self.fail(f["values"].line, f"{e.kind} {e.name}: {len(times)} switching times need "
                                        f"{len(times) + 1} values (one before each time and "
                                        f"one after the last), not {len(values)}")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            self.fail(f["times"].line, f"{e.kind} {e.name}: the switching times must increase")
        vals = [self.parse(Src(v, f["values"].line), f"{e.kind} {e.name}, value")
                for v in values]
        return {"times": [float(t) for t in times], "values": vals}

    # -- combinations
    def run(self) -> ModelSpec:
        """The model with its initial combination generated, the others as stubs."""
        self.read()
        if self.errors:
            raise ModelError(self.errors)
        start = self.initial_combination()
        if self.errors:
            raise ModelError(self.errors)
        self.order: list[tuple[str, ...]] = [start]  # append-only: mode indices stay
        self.by_name = {self.mode_name(start): start}
        self.transitions: dict[tuple[str, ...], list[tuple[Any, ...]]] = {}
        self.explore_combination(start)
        return self.spec_now()

    @property
    def complete(self) -> bool:
        """True when every reachable combination is generated."""
        return len(self.transitions) == len(self.order)

    def explore(self, mode: str) -> ModelSpec:
        """The model with combination ``mode`` (a stub so far) generated too.

        Raises
        ------
        ModelError
            If its equations or transitions cannot be generated (with ``FILE:LINE``), or
            the model would have more than :data:`MAX_COMBINATIONS` combinations.
        """
        self.explore_combination(self.by_name[mode])
        return self.spec_now()

    def combination_of(self, mode: str) -> tuple[str, ...] | None:
        """The combination a mode name stands for, or None if it names none."""
        return combination_of(mode, [e.modes() for e in self.elements])

    def reach(self, mode: str) -> ModelSpec:
        """The model with combination ``mode`` generated, whether or not a transition leads
        there yet (a run asked to start in it)."""
        combo = self.combination_of(mode)
        if combo is None:
            raise KeyError(mode)
        self.name_combination(combo)
        self.explore_combination(combo)
        return self.spec_now()

    def explore_all(self) -> ModelSpec:
        """The model with every reachable combination generated."""
        k = 0
        while k < len(self.order):
            if self.order[k] not in self.transitions:
                self.explore_combination(self.order[k])
            k += 1
        return self.spec_now()

    def explore_combination(self, combo: tuple[str, ...]) -> None:
        if combo in self.transitions:
            return
        out = self.events(combo)
        if self.errors:
            errors, self.errors = self.errors, []
            raise ModelError(errors)
        for _label, _guard, _direction, target, *_ in out:
            self.name_combination(target)
        self.transitions[combo] = out

    def name_combination(self, combo: tuple[str, ...]) -> None:
        """Give ``combo`` the next mode index (a stub until it is explored)."""
        if self.mode_name(combo) in self.by_name:
            return
        if len(self.order) >= MAX_COMBINATIONS:
            raise ModelError(Diagnostic(
                self.file, self.elements[0].line if self.elements else None,
                f"the elements have more than {MAX_COMBINATIONS} reachable mode "
                "combinations; split the model or remove elements"))
        self.order.append(combo)
        self.by_name[self.mode_name(combo)] = combo

    def spec_now(self) -> ModelSpec:
        """The model as generated so far: explored combinations with their equations and
        transitions, the others (their targets) as stubs."""
        names = {c: self.mode_name(c) for c in self.order}
        line = self.elements[0].line if self.elements else None
        modes = {}
        for combo in self.order:
            description = ", ".join(f"{e.name} {m}" for e, m in zip(
                self.elements, combo, strict=True))
            if combo not in self.transitions:
                modes[names[combo]] = ModeSpec(name=names[combo], line=line,
                                               description=description, terminal=True,
                                               unexplored=True)
                continue
            data = self.combination(combo)
            trs = []
            for k, (label, guard, direction, target, cond, reset, rank, words) in enumerate(
                    self.transitions[combo]):
                trs.append(TransitionSpec(
                    source=names[combo], target=names[target], index=k, line=guard.line,
                    target_line=guard.line, guard=guard, direction=direction,
                    condition=cond, reset=reset, priority=k + 1, priority_line=guard.line,
                    label=label, rank=rank, condition_text=words))
            modes[names[combo]] = ModeSpec(
                name=names[combo], line=line, description=description,
                terminal=not trs,  # nothing can change (e.g. a network without elements)
                definitions={k: Src(v, line) for k, v in data["definitions"].items()},
                flow={k: Src(v, line) for k, v in data["held"].items()},
                transitions=trs)
        regions = tuple((e.name, tuple(c[i] for c in self.order))
                        for i, e in enumerate(self.elements))
        return replace(self.spec, modes=modes, initial_mode=Src(names[self.order[0]], None),
                       regions=regions, initial_checks=tuple(self.initial_checks),
                       element_modes=tuple(e.modes() for e in self.elements),
                       composition=self)

    def mode_name(self, combo: tuple[str, ...]) -> str:
        if not combo:
            return "linear"  # a network without switching elements
        return combo[0] if len(combo) == 1 else "__".join(combo)

    def initial_combination(self) -> tuple[str, ...]:
        s = self.spec
        x0: dict[sp.Symbol, float] = {}
        for x in self.states:
            src = s.initial_state.get(x)
            v = 0.0
            if src is not None:
                try:
                    v = self.value(parse(src.raw, self.params)) or 0.0
                except ExpressionError:
                    v = 0.0  # reported by the compiler
            x0[symbol(x)] = v
        t0 = float(s.initial_time)
        self.initial_checks: list[tuple[Any, str]] = []
        combo = []
        for e in self.elements:
            given = self.initial_modes.get(e.name)
            if given is not None:
                if given.raw not in e.modes():
                    self.fail(given.line, f"{e.kind} {e.name} has no mode '{given.raw}' "
                                          f"(its modes: {', '.join(e.modes())})")
                combo.append(str(given.raw))
                continue
            combo.append(self._initial_mode(e, x0, t0))
            self._initial_check(e, combo[-1], t0)
        for name, src in self.initial_modes.items():
            if name not in self.parts:
                self.fail(src.line, f"initial mode given for '{name}', which is not an element")
        return tuple(combo)

    def _at_start(self, e: Any, x0: dict[sp.Symbol, float], t0: float) -> float:
        """``e`` at the initial state and time, for the default parameters."""
        e = e.xreplace(x0)
        for u in self.inputs:
            src = self.spec.inputs[u].value
            try:
                ut = parse(src.raw, self.params, allow_t=True).xreplace(
                    {sp.Symbol("t", real=True): t0})
            except ExpressionError:
                ut = sp.Integer(0)
            e = e.xreplace({symbol(u): ut})
        return self.value(e) or 0.0

    def _initial_check(self, e: ElementSpec, mode: str, t0: float) -> None:
        """The condition on the parameters under which ``mode``, derived for the defaults,
        is the element's initial mode for other values too (kept when it may fail)."""
        if e.kind in ("schedule", "impact"):
            return
        x0: dict[sp.Symbol, Any] = {}
        for x in self.states:
            src = self.spec.initial_state.get(x)
            try:
                x0[symbol(x)] = parse(src.raw, self.params) if src is not None else sp.Integer(0)
            except ExpressionError:
                return  # reported by the compiler
        t = sp.Symbol("t", real=True)
        inputs = {}
        for u in self.inputs:
            try:
                inputs[symbol(u)] = parse(self.spec.inputs[u].value.raw, self.params,
                                          allow_t=True).xreplace({t: t0})
            except ExpressionError:
                return
        at0 = lambda v: v.xreplace(x0).xreplace(inputs)  # noqa: E731 - v: a parsed expression
        part = self.parts[e.name]
        if e.kind == "backlash":
            q, b = at0(part["angle"]), at0(part["half"])
            cond = {"contact_pos": q >= b, "contact_neg": q <= -b,
                    "free": sp.And(q < b, q > -b)}[mode]
        else:
            phases = {self.symbols[o.name]: self.parts[o.name]["values"][
                sum(1 for tt in self.parts[o.name]["times"] if tt <= t0)]
                for o in self.elements if o.kind == "schedule"}
            normal = None if part["normal"] is None else at0(part["normal"].xreplace(phases))
            if mode == "free":
                cond = normal <= 0
            else:
                slip = at0(part["slip"])
                cond = {"forward": slip > 0, "backward": slip < 0,
                        "stuck": sp.And(slip <= 0, -slip <= 0)}[mode]
                if normal is not None:
                    cond = sp.And(cond, normal > 0)
        if cond.xreplace(self.signed) is sp.true:
            return
        self.initial_checks.append((cond, (
            f"{e.kind} {e.name} starts in mode '{mode}', derived from the initial state for "
            "the default parameters; for these values the initial state puts it in another "
            f"mode (the condition '{cond}' fails): give its mode in initial.modes, or start "
            "from a state that agrees")))

    def _initial_mode(self, e: ElementSpec, x0: dict[sp.Symbol, float], t0: float) -> str:
        part = self.parts[e.name]
        if e.kind == "schedule":
            return f"phase{sum(1 for t in part['times'] if t <= t0)}"
        if e.kind == "impact":
            return "free"
        if e.kind == "backlash":
            q = x0[part["angle"]]
            b = self.value(part["half"]) or 0.0
            return "contact_pos" if q >= b else "contact_neg" if q <= -b else "free"
        phases = {self.symbols[o.name]: self.parts[o.name]["values"][
            sum(1 for t in self.parts[o.name]["times"] if t <= t0)]
            for o in self.elements if o.kind == "schedule"}
        if part["normal"] is not None and self._at_start(
                part["normal"].xreplace(phases), x0, t0) <= 0:
            return "free"
        slip = x0[part["slip"]]
        return "forward" if slip > 0 else "backward" if slip < 0 else "stuck"

    def combination(self, combo: tuple[str, ...]) -> dict[str, Any]:
        """The equations of one combination: element values, held states, the flow of
        every clutch's slip."""
        data = self.cache.get(combo)
        if data is not None:
            return data
        sub: dict[sp.Symbol, Any] = {}
        for e, m in zip(self.elements, combo, strict=True):
            if e.kind == "schedule":
                sub[self.symbols[e.name]] = self.parts[e.name]["values"][int(m[5:])]
        local: dict[str, dict[str, Any]] = {}
        stuck = []
        for e, m in zip(self.elements, combo, strict=True):
            part = self.parts[e.name]
            if e.kind == "clutch":
                lp = {k: (v.xreplace(sub) if v is not None else None) for k, v in part.items()
                      if k != "slip"}
                lp["slip"] = part["slip"]
                local[e.name] = lp
                if m == "stuck":
                    stuck.append(e)
                    continue
                sub[self.symbols[e.name]] = {"free": sp.Integer(0), "forward": lp["kinetic"],
                                             "backward": -lp["kinetic"]}[m]
            elif e.kind == "impact":
                sub[self.symbols[e.name]] = sp.Integer(0)  # impulsive: nothing between impacts
            elif e.kind == "backlash":
                k, b, c = part["stiffness"], part["half"], part["damping"]
                q, v = part["angle"], part["speed"]
                sub[self.symbols[e.name]] = {"free": sp.Integer(0),
                                             "contact_pos": k * (q - b) + c * v,
                                             "contact_neg": k * (q + b) + c * v}[m]
        # Only the clutches' slip equations are read here (the stuck torques, the
        # accelerations of consistency); the mode's flow is the model's with ``sub``.
        slips = {lp["slip"] for lp in local.values()}
        flow = {x: f.xreplace(sub) for x, f in self.flow.items() if x in slips}
        held: dict[str, Any] = {}
        if stuck:
            taus = [self.symbols[e.name] for e in stuck]
            eqs = [flow[local[e.name]["slip"]] for e in stuck]
            try:
                A, rhs = sp.linear_eq_to_matrix(eqs, taus)
            except (sp.PolynomialError, ValueError):
                A = None
            if A is None or A.det() == 0:
                self.fail(stuck[0].line, "the torques of the stuck elements "
                          f"{', '.join(e.name for e in stuck)} are not determined by the flow "
                          "(their slip speeds' equations do not contain their torques "
                          "independently)")
                solution = [sp.Integer(0)] * len(stuck)
            else:
                zero = {local[e.name]["slip"]: 0 for e in stuck}
                solution = self.solve_linear(A, [r.xreplace(zero) for r in rhs])
            tsub = dict(zip(taus, solution, strict=True))
            sub.update(tsub)
            flow = {x: f.xreplace(tsub) for x, f in flow.items()}
            for e in stuck:
                slip = local[e.name]["slip"]
                held[slip.name] = sp.Integer(0)
                flow[slip] = sp.Integer(0)
                for x, f in self.flow.items():  # the relative angle stops too
                    if f == slip:
                        held[x.name] = sp.Integer(0)
        data = {"definitions": {s.name: v for s, v in sub.items()}, "held": held,
                "flow": flow, "values": sub, "local": local}
        self.cache[combo] = data
        return data

    # -- events
    def events(self, combo: tuple[str, ...]) -> list[tuple[Any, ...]]:
        """Every transition out of ``combo``: (label, guard, direction, target, condition,
        reset, rank, the condition in words), grouped by event, candidates in order."""
        data = self.combination(combo)
        out: list[tuple[Any, ...]] = []
        events = [(i, guard, direction, options) for i, e in enumerate(self.elements)
                  for guard, direction, options in self.element_events(e, combo[i], data)
                  if guard.free_symbols & (self.xs | self.us)]  # else it never crosses zero
        for i, guard, direction, options in events:
            e, m = self.elements[i], combo[i]
            # Elements whose event is this very guard (a symmetric design) change together.
            together = {j: opts for j, g, d, opts in events if j != i and d == direction
                        and sp.expand(g - guard) == 0}
            gsrc = Src(guard, e.line)
            for target, cond, reset, rank, words in self.candidates(combo, i, options,
                                                                   together):
                own = f"{e.name} impact" if e.kind == "impact" else f"{e.name} {m}->{target[i]}"
                label = own + "".join(
                    f", {o.name} {combo[j]}->{target[j]}"
                    for j, o in enumerate(self.elements) if j != i and target[j] != combo[j])
                out.append((label, gsrc, direction, target, cond, reset, rank, words))
        return out

    def element_events(self, e: ElementSpec, m: str, data: dict[str, Any]
                       ) -> list[tuple[Any, str, tuple[str, ...]]]:
        part = self.parts[e.name]
        if e.kind == "schedule":
            k = int(m[5:])
            if k >= len(part["times"]):
                return []
            return [(symbol(CLOCK) - part["times"][k], "rising", (f"phase{k + 1}",))]
        if e.kind == "impact":
            q = part["angle"]
            return ([(q - part["upper"], "rising", ("free",))] if part["upper"] is not None
                    else []) + ([(q - part["lower"], "falling", ("free",))]
                                if part["lower"] is not None else [])
        if e.kind == "backlash":
            q, b = part["angle"], part["half"]
            return {"contact_pos": [(q - b, "falling", ("free",))],
                    "contact_neg": [(q + b, "rising", ("free",))],
                    "free": [(q - b, "rising", ("contact_pos",)),
                             (q + b, "falling", ("contact_neg",))]}[m]
        lp = data["local"][e.name]
        ev: list[tuple[Any, str, tuple[str, ...]]] = []
        if m == "forward":
            ev.append((lp["slip"], "falling", ("stuck", "backward")))
        elif m == "backward":
            ev.append((lp["slip"], "rising", ("stuck", "forward")))
        elif m == "stuck":
            tau = data["values"][self.symbols[e.name]]
            ev.append((tau - lp["static"], "rising", ("forward",)))
            ev.append((tau + lp["static"], "falling", ("backward",)))
        if lp["normal"] is not None:
            if m == "free":
                ev.append((lp["normal"], "rising", ("stuck", "forward", "backward")))
            else:
                ev.append((lp["normal"], "falling", ("free",)))
        return ev

    def candidates(self, combo: tuple[str, ...], i: int, options: tuple[str, ...],
                   together: dict[int, tuple[str, ...]] | None = None
                   ) -> list[tuple[tuple[str, ...], Src | None, dict[str, Src], int, str | None]]:
        """The consistent continuations of an event of element ``i``, in order of preference,
        each with its preference class (fewer changes, then more elements stuck: equal
        classes are equally preferred, and the order between them is the elements')."""
        el = self.elements
        line = el[i].line
        if el[i].kind == "impact":
            return self.impact_candidates(combo, i)
        depends: list[int] = []  # clutches whose normal force the schedule element switches
        if el[i].kind == "schedule":
            s = self.symbols[el[i].name]
            depends = [j for j, e in enumerate(el) if e.kind == "clutch" and any(
                v is not None and s in v.free_symbols for k, v in self.parts[e.name].items()
                if k != "slip")]
        stuck = [j for j, e in enumerate(el) if j != i and j not in depends
                 and e.kind == "clutch" and combo[j] == "stuck"]
        variants = []
        for opt in options:
            for free_choice in itertools.product(*[el[j].modes() for j in depends]):
                base = list(combo)
                base[i] = opt
                for j, mj in zip(depends, free_choice, strict=True):
                    base[j] = mj
                variants.append(tuple(base))
                for j in stuck:  # one other stuck element may break loose
                    for d in ("forward", "backward"):
                        v = list(base)
                        v[j] = d
                        variants.append(tuple(v))
                if together:  # or every element on the same guard changes with it
                    v = list(base)
                    for j, opts in together.items():
                        v[j] = opt if opt in opts else opts[0]
                    variants.append(tuple(v))
        changes = lambda t: sum(a != b for a, b in zip(t, combo, strict=True))  # noqa: E731
        variants.sort(key=lambda t: (changes(t), [CLUTCH_MODES.index(m) if m in CLUTCH_MODES
                                                  and m != "stuck" else 0 for m in t]))
        out = []
        for target in dict.fromkeys(variants):
            reset = {}
            for j, e in enumerate(el):
                if e.kind == "clutch" and target[j] == "stuck" and combo[j] != "stuck":
                    reset[self.parts[e.name]["slip"].name] = Src(0, line)
            rank = self.preference(combo, target)
            for conds, words in self.consistency(combo, i, target):
                out.append((target, Src(sp.And(*conds, evaluate=False), line) if conds else None,
                            reset, rank, " and ".join(words) or None))
        return out

    def impact_candidates(self, combo: tuple[str, ...], i: int
                          ) -> list[tuple[tuple[str, ...], Src | None, dict[str, Src], int,
                                          str | None]]:
        """The continuations of an impact of element ``i``: the state jumps by the impulse
        through the impact's torque channel that reverses its relative speed times the
        restitution (Newton's law). No clutch passes an impulse (its torque is finite), so
        every engaged clutch whose slip jumps slips afterwards the way it jumped, and every
        other stuck one must hold its torque within its limit at the new state."""
        e, line = self.elements[i], self.elements[i].line
        part = self.parts[e.name]
        tau = self.symbols[e.name]
        channel = {x: sp.diff(f, tau) for x, f in self.flow.items()}
        if any(c.free_symbols & (self.xs | self.us | set(self.symbols.values()))
               for c in channel.values()) or channel[part["speed"]] == 0:
            self.fail(line, f"impact {e.name}: its torque '{tau}' must enter the flow with "
                            f"coefficients of parameters alone, and the flow of its speed "
                            f"'{part['speed']}' must contain it")
            return []
        impulse = -(1 + part["restitution"]) * part["speed"] / channel[part["speed"]]
        jump = {x: self.tidy(c * impulse) for x, c in channel.items() if c != 0}
        after = {x: x + d for x, d in jump.items()}
        reset = {x.name: Src(self.tidy(v), line) for x, v in after.items()}
        data = self.combination(combo)
        jumping = [j for j, o in enumerate(self.elements) if o.kind == "clutch"
                   and combo[j] != "free" and data["local"][o.name]["slip"] in jump]
        holding = [j for j, o in enumerate(self.elements) if o.kind == "clutch"
                   and combo[j] == "stuck" and j not in jumping]
        variants = []
        for ways in itertools.product(("forward", "backward"), repeat=len(jumping)):
            base = list(combo)
            for j, way in zip(jumping, ways, strict=True):
                base[j] = way
            variants.append((tuple(base), None))
            for j in holding:  # or one clutch that holds breaks loose at once
                for way in ("forward", "backward"):
                    v = list(base)
                    v[j] = way
                    variants.append((tuple(v), j))
        out = []
        for target_t, broken in variants:
            conds: list[Any] = []
            for j in jumping:
                slip = self.parts[self.elements[j].name]["slip"]
                conds.append(self.compare(sp.StrictGreaterThan, (
                    1 if target_t[j] == "forward" else -1) * sp.expand(after[slip]), 0))
            tdata = self.combination(target_t)
            if broken is not None:
                slip = self.parts[self.elements[broken].name]["slip"]
                conds.append(self.compare(sp.StrictGreaterThan, (
                    1 if target_t[broken] == "forward" else -1) * sp.expand(
                        tdata["flow"][slip].xreplace(after)), 0))
            for j, o in enumerate(self.elements):
                if o.kind == "clutch" and target_t[j] == "stuck":
                    t_j = tdata["values"][self.symbols[o.name]].xreplace(after)
                    static = tdata["local"][o.name]["static"].xreplace(after)
                    conds += [self.compare(sp.LessThan, sp.expand(t_j), static),
                              self.compare(sp.LessThan, sp.expand(-t_j), static)]
            kept = self.decided(conds)
            if kept is None:
                continue
            rank = self.preference(combo, target_t)
            words = [f"{self.elements[j].name} slipping {target_t[j]} after the impact"
                     for j in jumping]
            if broken is not None:
                words.append(f"{self.elements[broken].name} accelerating {target_t[broken]} "
                             "after the impact")
            words += [f"{o.name}'s torque within its static limit after the impact"
                      for j, o in enumerate(self.elements)
                      if o.kind == "clutch" and target_t[j] == "stuck"]
            out.append((target_t, Src(sp.And(*kept, evaluate=False), line) if kept else None,
                        dict(reset), rank, " and ".join(words) if kept else None))
        return out

    def preference(self, combo: tuple[str, ...], target: tuple[str, ...]) -> int:
        """The preference class of continuing from ``combo`` in ``target``: fewer elements
        changing, then more clutches stuck (lower is preferred; equal is a tie)."""
        changes = sum(a != b for a, b in zip(target, combo, strict=True))
        return 64 * changes + sum(1 for j, e in enumerate(self.elements)
                                  if e.kind == "clutch" and target[j] != "stuck")

    def consistency(self, combo: tuple[str, ...], i: int, target: tuple[str, ...]
                    ) -> list[tuple[list[Any], list[str]]]:
        """The ways ``target`` can be consistent at an event of element ``i`` in ``combo``:
        alternative lists of comparisons, each with what they say in words (none if it
        never is)."""
        conds: list[tuple[int, str]] = []  # pieces (element, what), all needed
        either: list[list[tuple[int, str]]] = [[]]  # alternatives (engaging at zero slip)
        for j, e in enumerate(self.elements):
            if e.kind != "clutch":
                continue
            m, before = target[j], combo[j]
            if self.parts[e.name]["normal"] is not None and (
                    j == i or m != before or self.elements[i].kind == "schedule"):
                conds.append((j, "free" if m == "free" else "pressed"))
            if m == "stuck":
                conds.append((j, "within"))
                if before == "free":  # engaging: only at zero slip
                    conds.append((j, "at_rest"))
            elif m in ("forward", "backward") and m != before:
                if before == "free":  # engaging: slipping already, or breaking away at once
                    either = [a + b for a in either for b in (
                        [(j, "slipping")], [(j, "at_rest"), (j, "accel")])]
                elif not (j == i and before == "stuck"):
                    # From zero slip it must accelerate that way (the element's own
                    # breakaway needs no test: its guard crossing is the reason).
                    conds.append((j, "accel"))
        out = []
        for extra in either:
            rels: list[Any] = []
            words: list[str] = []
            for j, what in conds + extra:
                got = self.piece(target, j, what)
                if got is None:
                    break
                if got:
                    rels.extend(got)
                    words.append(PHRASES[what].format(
                        e=self.elements[j].name, way=target[j]))
            else:
                out.append((rels, words))
        return out

    def piece(self, target: tuple[str, ...], j: int, what: str) -> tuple[Any, ...] | None:
        """One part of a consistency condition of element ``j`` in ``target``, with the
        parts the parameters decide left out; None if it is false (kept per composer)."""
        key = (target, j, what)
        if key not in self.pieces:
            self.pieces[key] = self._piece(target, j, what)
        return self.pieces[key]

    def _piece(self, target: tuple[str, ...], j: int, what: str) -> tuple[Any, ...] | None:
        data = self.combination(target)
        e = self.elements[j]
        lp = data["local"][e.name]
        sign = 1 if target[j] == "forward" else -1
        le, gt = sp.LessThan, sp.StrictGreaterThan
        if what == "free":
            rel = [self.compare(le, lp["normal"], 0)]
        elif what == "pressed":
            rel = [self.compare(gt, lp["normal"], 0)]
        elif what == "within":
            tau = data["values"][self.symbols[e.name]]
            # Two comparisons (sympy would pull factors out of an abs).
            rel = [self.compare(le, tau, lp["static"]), self.compare(le, -tau, lp["static"])]
        elif what == "at_rest":
            rel = [self.compare(le, lp["slip"], 0), self.compare(le, -lp["slip"], 0)]
        elif what == "slipping":
            rel = [self.compare(gt, sign * lp["slip"], 0)]
        else:  # "accel"
            rel = [self.compare(gt, sp.expand(sign * data["flow"][lp["slip"]]), 0)]
        kept = self.decided(rel)
        return None if kept is None else tuple(kept)

    def compare(self, relation: Any, a: Any, b: Any) -> Any:
        """``relation(a, b)``; left as written where it involves the state or the inputs
        (sympy's attempt to decide the sign of a long expression is what costs, and the
        state decides it anyway)."""
        # (a and b are parsed or derived expressions, or the number 0: never text)
        a, b = (v if isinstance(v, sp.Basic) else sp.Integer(v) for v in (a, b))
        if (a.free_symbols | b.free_symbols) & (self.xs | self.us):
            return relation(a, b, evaluate=False)
        return relation(a, b)

    def decided(self, conds: list[Any]) -> list[Any] | None:
        """``conds`` without those that hold for every parameter value the model allows
        (its declared signs and minimums); None if one of them never holds. Other parts of
        parameters alone stay in the condition, judged for each parameter set (a sweep may
        change their truth)."""
        kept = []
        for c in conds:
            parts = c.args if isinstance(c, sp.And) else (c,)
            for p in parts:
                q = p if p.free_symbols & (self.xs | self.us) else p.xreplace(self.signed)
                if q is sp.true:
                    continue
                if q is sp.false:
                    return None
                kept.append(p)
        return kept


# What each part of a consistency condition says (``{e}`` the element, ``{way}`` its mode).
PHRASES = {"free": "{e} unpressed", "pressed": "{e} pressed",
           "within": "{e}'s torque within its static limit", "at_rest": "{e} at zero slip",
           "slipping": "{e} slipping {way}", "accel": "{e} accelerating {way}"}

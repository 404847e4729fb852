"""A lumped torsional network -> states, equations and switching elements.

Driveline engineers think in inertias, springs, dampers, torque sources,
clutches and backlash, connected by name. This front end writes the
equations: the coordinates are the relative angle and speed across each edge
of a spanning tree of the network (clutches first, then backlash, springs and
dampers, in the order declared), so that a clutch's slip speed and a
backlash's relative angle are states, and a network not tied to the ground
keeps its rigid-body motion in one extra state (the speed of the last
inertia), which nothing else depends on. The acceleration of inertia ``i`` is
its net torque over its inertia; an edge ``a -> b`` accelerates as
``a'' - b''``. Clutches and backlash become :mod:`~pwsys.spec.compose`
elements; the product of their modes is generated there.

Names made here: states ``E_phi_rel`` (rad) and ``E_w_rel`` (rad/s) for each
tree edge ``E``, ``J_w`` for the reference inertia ``J``; outputs ``J_w`` for
every other inertia and ``E_tau`` for every clutch and backlash (the torque it
passes from its first to its second inertia).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import sympy as sp

from ..errors import Diagnostic, ModelError
from .compose import ElementSpec
from .expressions import ExpressionError, parse, symbol
from .loader import Document
from .model_spec import Src, StateSpec

GROUND = "ground"
KINDS = ("clutches", "backlash", "stops", "springs", "dampers")  # the order edges join the tree
_SINGULAR = {"clutches": "clutch", "backlash": "backlash", "stops": "stop", "springs": "spring",
             "dampers": "damper"}


@dataclass
class NetworkModel:
    """What a network declares, written as a model's states, flow and elements."""

    states: dict[str, StateSpec]
    flow: dict[str, Src]
    outputs: dict[str, Src]
    output_units: dict[str, str]
    initial_state: dict[str, Src]
    elements: list[ElementSpec] = field(default_factory=list)


def network_model(doc: Document, names: list[str]) -> NetworkModel:
    """The states, flow, outputs and elements of ``doc``'s ``network``.

    ``names`` are the parameters, inputs and definitions the network's
    expressions may use.

    Raises
    ------
    ModelError
        On an element between unknown inertias (or an inertia and itself), a
        network that is not connected, and clutches that close a loop; each
        with ``FILE:LINE``.
    """
    return _Writer(doc, names).run()


@dataclass
class _Edge:
    name: str
    kind: str
    a: str
    b: str
    line: int | None
    fields: dict[str, Any]


class _Writer:
    def __init__(self, doc: Document, names: list[str]):
        self.doc = doc
        self.nw = doc.data["network"]
        self.names = names
        self.errors: list[Diagnostic] = []

    def fail(self, path: tuple[Any, ...], message: str) -> None:
        self.errors.append(self.doc.error(("network",) + path, message))

    def src(self, path: tuple[Any, ...], raw: Any) -> Src:
        return Src(raw, self.doc.line(("network",) + path))

    def expr(self, path: tuple[Any, ...], raw: Any, extra: list[str] = ()) -> Any:
        try:
            return parse(raw, self.names + list(extra))
        except ExpressionError as exc:
            self.fail(path, f"network/{'/'.join(map(str, path))}: {exc}")
            return sp.Integer(0)

    def run(self) -> NetworkModel:
        nw = self.nw
        self.inertias: dict[str, Any] = {}
        self.speeds: dict[str, Any] = {}
        for name, val in nw["inertias"].items():
            if name == GROUND:
                self.fail(("inertias", name), f"'{GROUND}' is the fixed frame, not an inertia")
                continue
            val = val if isinstance(val, dict) else {"inertia": val}
            self.inertias[name] = self.expr(("inertias", name), val["inertia"])
            self.speeds[name] = val.get("speed", 0)
        edges: list[_Edge] = []
        for kind in KINDS:
            for name, val in (nw.get(kind) or {}).items():
                a, b = val["between"]
                for end in (a, b):
                    if end != GROUND and end not in self.inertias:
                        self.fail((kind, name, "between"),
                                  f"{_SINGULAR[kind]} {name}: "
                                  f"'{end}' is not an inertia (inertias: "
                                  f"{', '.join(self.inertias)}; or '{GROUND}')")
                if a == b:
                    self.fail((kind, name, "between"), f"{name} connects {a} to itself")
                edges.append(_Edge(name, kind, a, b, self.doc.line(("network", kind, name)),
                                   val))
        for node, _ in (nw.get("torques") or {}).items():
            if node not in self.inertias:
                self.fail(("torques", node), f"torque on '{node}', which is not an inertia "
                                             f"(inertias: {', '.join(self.inertias)})")
        if self.errors:
            raise ModelError(self.errors)
        graph = nx.MultiGraph()
        graph.add_nodes_from(self.inertias)
        for e in edges:
            graph.add_edge(e.a, e.b)
        if not nx.is_connected(graph):
            parts = sorted(sorted(c) for c in nx.connected_components(graph))
            self.fail(("inertias",), "the network is not connected: "
                      + "; ".join("{" + ", ".join(p) + "}" for p in parts)
                      + " move independently (connect them, or make separate models)")
            raise ModelError(self.errors)
        return self.write(edges)

    def write(self, edges: list[_Edge]) -> NetworkModel:
        tree, parent = self.spanning_tree(edges)
        grounded = GROUND in parent
        root = GROUND if grounded else list(self.inertias)[-1]
        # Absolute angle and speed of every inertia in the tree coordinates.
        q = {e.name: symbol(f"{e.name}_phi_rel") for e in tree}
        u = {e.name: symbol(f"{e.name}_w_rel") for e in tree}
        w_root = sp.Integer(0) if grounded else symbol(f"{root}_w")
        angle: dict[str, Any] = {root: sp.Integer(0)}
        speed: dict[str, Any] = {root: w_root}
        by_node: dict[str, list[_Edge]] = {}
        for e in tree:
            by_node.setdefault(e.a, []).append(e)
            by_node.setdefault(e.b, []).append(e)
        stack = [root]
        while stack:
            n = stack.pop()
            for e in by_node.get(n, []):
                other, sign = (e.a, 1) if e.b == n else (e.b, -1)
                if other in angle:
                    continue
                angle[other] = angle[n] + sign * q[e.name]
                speed[other] = speed[n] + sign * u[e.name]
                stack.append(other)
        rel_angle = lambda e: angle[e.a] - angle[e.b]  # noqa: E731
        rel_speed = lambda e: speed[e.a] - speed[e.b]  # noqa: E731
        torque = {n: sp.Integer(0) for n in self.inertias}
        torque[GROUND] = sp.Integer(0)
        for node, raw in (self.nw.get("torques") or {}).items():
            torque[node] += self.expr(("torques", node), raw)
        taus = {}
        # Energy bookkeeping: d(energy)/dt = power_in - power_loss, where a clutch or a
        # backlash takes tau * (w_a - w_b) (its friction, or its contact spring's work).
        energy = sum((J * speed[n] ** 2 / 2 for n, J in self.inertias.items()), sp.Integer(0))
        power_in = sum((torque[n] * speed[n] for n in self.inertias), sp.Integer(0))
        power_loss = sp.Integer(0)
        for e in edges:
            path = (e.kind, e.name)
            if e.kind == "springs":
                k = self.expr(path + ("stiffness",), e.fields["stiffness"])
                tau = k * rel_angle(e)
                energy += k * rel_angle(e) ** 2 / 2
            elif e.kind == "dampers":
                c = self.expr(path + ("damping",), e.fields["damping"])
                tau = c * rel_speed(e)
                power_loss += c * rel_speed(e) ** 2
            else:
                tau = taus[e.name] = symbol(f"{e.name}_tau")
                power_loss += tau * rel_speed(e)
            # A connection passes tau from a to b: it acts as -tau on a, +tau on b.
            torque[e.a] -= tau
            torque[e.b] += tau
        accel = {n: torque[n] / J for n, J in self.inertias.items()}
        accel[GROUND] = sp.Integer(0)
        states: dict[str, StateSpec] = {}
        flow: dict[str, Src] = {}
        init: dict[str, Src] = {}
        # A relative angle no spring, backlash or flow reads is cyclic (across a clutch
        # alone): it drifts and periodicity ignores it.
        used = {v.name for f in accel.values() for v in f.free_symbols}
        used |= {f"{e.name}_phi_rel" for e in tree if e.kind in ("backlash", "stops")}
        for e in tree:
            line = e.line
            qa, ua = f"{e.name}_phi_rel", f"{e.name}_w_rel"
            states[qa] = StateSpec(qa, line, "rad", f"relative angle across {e.name} "
                                   f"({e.a} - {e.b})", cyclic=qa not in used)
            states[ua] = StateSpec(ua, line, "rad/s", f"relative speed across {e.name} "
                                   f"({e.a} - {e.b})")
            flow[qa] = Src(u[e.name], line)
            flow[ua] = Src(sp.expand(accel[e.a] - accel[e.b]), line)
            init[ua] = Src(self._speed(e.a) - self._speed(e.b), line)
        if not grounded:
            line = self.doc.line(("network", "inertias", root))
            # The rigid-body motion: nothing depends on it, so periodicity ignores it.
            states[f"{root}_w"] = StateSpec(f"{root}_w", line, "rad/s",
                                            f"absolute speed of {root}", cyclic=True)
            flow[f"{root}_w"] = Src(sp.expand(accel[root]), line)
            init[f"{root}_w"] = Src(self._speed(root), line)
        outputs: dict[str, Src] = {}
        units: dict[str, str] = {}
        for n in self.inertias:
            if n != root:
                outputs[f"{n}_w"] = Src(speed[n], self.doc.line(("network", "inertias", n)))
                units[f"{n}_w"] = "rad/s"
        line = self.doc.line(("network",))
        for name, e, unit in (("energy", energy, "J"), ("power_in", power_in, "W"),
                              ("power_loss", power_loss, "W")):
            outputs[name] = Src(sp.expand(e), line)
            units[name] = unit
        elements = []
        for e in edges:
            if e.kind == "clutches":
                if e not in tree:
                    self.fail(("clutches", e.name), f"clutch {e.name} closes a loop of "
                              "clutches: its slip is fixed by the others' (remove it or put "
                              "a spring in the loop)")
                    continue
                fields = {k: self.src(("clutches", e.name, k), v) for k, v in e.fields.items()
                          if k != "between"}
                fields.update(slip=Src(f"{e.name}_w_rel", e.line),
                              torque=Src(f"{e.name}_tau", e.line))
                elements.append(ElementSpec(e.name, "clutch", e.line, fields))
            elif e.kind in ("backlash", "stops"):  # on the relative angle and speed
                if e not in tree:
                    self.fail((e.kind, e.name), f"{_SINGULAR[e.kind]} {e.name} closes a loop "
                              "with clutches, backlash or stops; not supported")
                    continue
                fields = {k: self.src((e.kind, e.name, k), v) for k, v in e.fields.items()
                          if k != "between"}
                fields.update(angle=Src(f"{e.name}_phi_rel", e.line),
                              speed=Src(f"{e.name}_w_rel", e.line),
                              torque=Src(f"{e.name}_tau", e.line))
                elements.append(ElementSpec(e.name, "backlash" if e.kind == "backlash"
                                            else "impact", e.line, fields))
            if e.kind in ("clutches", "backlash"):
                outputs[f"{e.name}_tau"] = Src(f"{e.name}_tau", e.line)
                units[f"{e.name}_tau"] = "N m"
        if self.errors:
            raise ModelError(self.errors)
        return NetworkModel(states, flow, outputs, units, init, elements)

    def _speed(self, node: str) -> Any:
        if node == GROUND:
            return sp.Integer(0)
        return self.expr(("inertias", node), self.speeds[node])

    def spanning_tree(self, edges: list[_Edge]) -> tuple[list[_Edge], dict[str, str]]:
        """Edges joining the tree in order (clutches first), by union-find."""
        parent: dict[str, str] = {n: n for n in self.inertias}
        if any(GROUND in (e.a, e.b) for e in edges):
            parent[GROUND] = GROUND

        def find(n: str) -> str:
            while parent[n] != n:
                parent[n] = parent[parent[n]]
                n = parent[n]
            return n

        tree = []
        for e in edges:
            ra, rb = find(e.a), find(e.b)
            if ra != rb:
                parent[ra] = rb
                tree.append(e)
        return tree, parent

"""The mode graph, built and checked with networkx."""

from __future__ import annotations

import difflib

import networkx as nx

from ..errors import Diagnostic
from .model_spec import ModelSpec


def mode_graph(spec: ModelSpec) -> nx.MultiDiGraph:
    """Modes as nodes, transitions as edges (keyed by transition name)."""
    g = nx.MultiDiGraph(name=spec.name)
    for name, mode in spec.modes.items():
        g.add_node(name, terminal=mode.terminal, line=mode.line)
    for mode in spec.modes.values():
        for tr in mode.transitions:
            if tr.target in spec.modes:
                g.add_edge(tr.source, tr.target, key=tr.name, guard=tr.guard.raw,
                           direction=tr.direction, line=tr.line)
    return g


def check_graph(spec: ModelSpec) -> list[Diagnostic]:
    """Structural errors of the mode graph, one diagnostic per problem.

    Unknown targets and initial mode, modes not reachable from the initial
    mode, and modes with no way out that are not declared ``terminal``.
    """
    diags: list[Diagnostic] = []
    file = spec.file
    names = list(spec.modes)
    for mode in spec.modes.values():
        for tr in mode.transitions:
            if tr.target not in spec.modes:
                diags.append(Diagnostic(file, tr.target_line,
                                        f"transition {tr.source} -> '{tr.target}': unknown "
                                        f"target mode{_hint(tr.target, names)}"))
    init = spec.initial_mode.raw
    if init not in spec.modes:
        diags.append(Diagnostic(file, spec.initial_mode.line,
                                f"initial mode '{init}' is not a mode{_hint(init, names)}"))
        return diags
    g = mode_graph(spec)
    reachable = nx.descendants(g, init) | {init}
    for name, mode in spec.modes.items():
        # (A composed model's combination generated because a run was asked to start in
        # it need not be reachable from the initial one.)
        if name not in reachable and not spec.regions:
            diags.append(Diagnostic(file, mode.line,
                                    f"mode '{name}' is not reachable from the initial mode "
                                    f"'{init}'"))
        if g.out_degree(name) == 0 and not (mode.terminal or mode.nonlinear) and not any(
                tr.target not in spec.modes for tr in mode.transitions):
            diags.append(Diagnostic(file, mode.line,
                                    f"mode '{name}' has no way out (add a transition or "
                                    "declare it 'terminal: true')"))
    return diags


def _hint(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=1)
    return f" (did you mean '{close[0]}'?)" if close else f" (modes: {', '.join(choices)})"

"""Periodic steady state of a harmonically forced hybrid model, by shooting.

The period map ``x(t0) -> x(t0 + n T)`` is evaluated exactly by the engine,
with its Jacobian (mode exponentials times saltation matrices). Newton on
``P^n(x) - x = 0`` finds the orbit in a few map evaluations instead of the
hundreds of periods a lightly damped system needs to settle; the Jacobian's
eigenvalues are the Floquet multipliers. Cyclic states (which never enter the
equations) and states no visited mode changes are left out of the
periodicity condition. When Newton does not converge the orbit is sought by
plain integration, period by period, with period-n detection up to ``n_max``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.compiled import CompiledModelKernel, KernelRun, kernel_support
from ..core.engine import SimOptions, simulate
from ..core.model import HybridModel
from ..core.threads import single_threaded_blas
from ..core.trajectory import Segment, Trajectory, Transition
from ..errors import SimulationError
from .metrics import OutputStats, mode_fractions, segment_stats, segment_stats_many
from .sequence import rules_of, solve_sequence


@dataclass
class PeriodicOrbit:
    """A periodic steady state (or the honest report that none was found).

    Attributes
    ----------
    converged : bool
        True if an orbit was found to ``tol``.
    method : str
        ``"shooting"`` (Newton on the period map), ``"integration"`` (plain
        time integration settled), or ``"none"``.
    forcing_period : float
        ``T`` of the inputs (s).
    periods : int or None
        ``n`` of a period-n orbit.
    period : float or None
        ``n T``.
    t0, x0, mode0 :
        A point of the orbit: the state at the phase ``t0`` of the forcing.
    floquet_multipliers : ndarray
        Eigenvalues of the period-``n`` map's Jacobian (active states only).
    stable : bool or None
        All multipliers inside the unit circle (None if not converged).
    residual : float
        ``|P^n(x0) - x0|`` relative to ``1 + |x0|``.
    transitions : list of Transition
        The transitions over one orbit.
    outputs : dict of OutputStats
        Max, min, mean and rms of every state and output over the orbit
        (empty if ``steady_state(..., stats=False)``: see :func:`fill_statistics`).
    segments : list of Segment
        The orbit's exact flow pieces over its span (``nT``).
    mode_fraction : dict
        Time fraction of the orbit spent in each mode.
    """

    model: str
    parameters: dict[str, float]
    converged: bool
    method: str
    forcing_period: float
    periods: int | None
    t0: float
    x0: np.ndarray
    mode0: str
    floquet_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stable: bool | None = None
    residual: float = float("nan")
    iterations: int = 0
    periods_integrated: int = 0
    transitions: list[Transition] = field(default_factory=list)
    outputs: dict[str, OutputStats] = field(default_factory=dict)
    mode_fraction: dict[str, float] = field(default_factory=dict)
    active_states: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()
    message: str = ""
    engine: str = "numpy"  # which path computed it: "compiled", "numpy" or "smooth"
    segments: list[Segment] = field(default_factory=list, repr=False)

    @property
    def period(self) -> float | None:
        return None if self.periods is None else self.periods * self.forcing_period

    @property
    def transitions_per_period(self) -> float:
        """Transitions per forcing period over the orbit."""
        n = self.periods or 1
        return len(self.transitions) / n

    def entries_per_period(self, mode: str) -> float:
        """How often per forcing period the orbit enters ``mode``."""
        n = self.periods or 1
        return sum(tr.target == mode for tr in self.transitions) / n

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``pwsys steady``."""
        counts: dict[str, int] = {}
        for tr in self.transitions:
            key = f"{tr.source}->{tr.target}"
            counts[key] = counts.get(key, 0) + 1
        return {
            "model": self.model,
            "parameters": self.parameters,
            "converged": self.converged,
            "method": self.method,
            "message": self.message,
            "engine": self.engine,
            "forcing_period": self.forcing_period,
            "period": self.period,
            "periods": self.periods,
            "residual": self.residual,
            "iterations": self.iterations,
            "periods_integrated": self.periods_integrated,
            "stable": self.stable,
            "floquet_multipliers": [[float(m.real), float(m.imag)]
                                    for m in self.floquet_multipliers],
            "floquet_moduli": [float(abs(m)) for m in self.floquet_multipliers],
            "active_states": list(self.active_states),
            "t0": self.t0,
            "x0": dict(zip(self.state_names, map(float, self.x0), strict=True)),
            "mode0": self.mode0,
            "transitions_per_period": self.transitions_per_period,
            "transition_counts": counts,
            "mode_fraction": self.mode_fraction,
            "outputs": {k: v.as_dict() for k, v in self.outputs.items()},
            "transitions": [{"t": tr.t, "from": tr.source, "to": tr.target,
                             "guard": tr.guard} for tr in self.transitions],
        }


@dataclass(frozen=True)
class OrbitGuess:
    """A start for the steady-state search, with the structure of the orbit expected.

    What a sweep predicts for its next point from the orbits before it.

    Attributes
    ----------
    x0 : ndarray
        Guess of the state at the forcing phase ``t0``.
    mode0 : str
        The mode at ``t0``.
    transitions : tuple of Transition
        The transitions of one period expected, in order (a nearby orbit's).
    phases : tuple of float
        Their expected times as fractions of the orbit's span (``n T``) after ``t0``.
    periods : int
        ``n`` of the period-n orbit expected (the fixed-sequence start is made for
        ``n = 1`` only; other guesses start Newton as they are).
    """

    x0: np.ndarray
    mode0: str
    transitions: tuple[Transition, ...] = ()
    phases: tuple[float, ...] = ()
    periods: int = 1


def event_phases(orbit: PeriodicOrbit) -> tuple[float, ...]:
    """Times of the orbit's transitions as fractions of its period after ``t0``."""
    span = (orbit.periods or 1) * orbit.forcing_period
    return tuple((tr.t - orbit.t0) / span for tr in orbit.transitions)


def _structure(guess: PeriodicOrbit | OrbitGuess
               ) -> tuple[Sequence[Transition], Sequence[float]]:
    if isinstance(guess, OrbitGuess):
        return guess.transitions, guess.phases
    return guess.transitions, event_phases(guess)


ENGINES = ("auto", "compiled", "numpy")


def forcing_period(model: HybridModel) -> float:
    """Common period of the model's harmonic inputs.

    Raises
    ------
    SimulationError
        If the model has no harmonic input, or incommensurate frequencies.
    """
    return period_of(model.generator.omegas)


def period_of(omegas: np.ndarray) -> float:
    """Common period of harmonic inputs of angular frequencies ``omegas`` (see
    :func:`forcing_period`)."""
    om = np.abs(np.asarray(omegas, dtype=float))
    om = om[om > 0]
    if om.size == 1 or (om.size and np.all(om == om[0])):
        return 2 * np.pi / float(om[0])
    if om.size == 0:
        raise SimulationError("the model has no harmonic input: a forced periodic steady "
                              "state needs one")
    base = om.min()
    denominators = []
    for w in om:
        frac = Fraction(float(w / base)).limit_denominator(64)
        if abs(float(frac) - w / base) > 1e-9 * w / base:
            raise SimulationError("the input frequencies are not commensurate: the forcing "
                                  "is not periodic")
        denominators.append(frac.denominator)
    lcm = int(np.lcm.reduce(denominators))
    return 2 * np.pi / base * lcm


class _Shooter:
    def __init__(self, model: HybridModel, t0: float, T: float, tol: float,
                 options: SimOptions, kernel: CompiledModelKernel | None = None):
        self.model = model
        self.t0 = t0
        self.T = T
        self.tol = tol
        self.options = options
        self.cyclic = model.cyclic
        self.kernel = kernel
        self.maps = 0
        self.fallbacks = 0  # kernel runs handed to the numpy engine
        self.stats = True  # False: orbit statistics left to fill_statistics (numpy path)
        self._moving: dict[int, np.ndarray] = {}  # per mode: the states its flow changes
        self.jumps = kernel is None  # starts moved onto orbits of structures (numpy path)
        self.jumped = False  # ... and one was

    def map(self, x: np.ndarray, mode: int, n: int, sensitivity: bool
            ) -> Trajectory | KernelRun:
        t_end = self.t0 + n * self.T
        self.maps += 1
        if self.kernel is not None:
            run = self.kernel.run(self.t0, t_end, x, mode, sensitivity=sensitivity,
                                  max_iterations=self.options.max_iterations)
            if run is not None:
                return run
            self.fallbacks += 1  # an event loop, Zeno, divergence: the reference engine says
        run = simulate(self.model, t_end, t0=self.t0, x0=x, mode=mode,
                       t_out=np.array([t_end]), options=self.options,
                       sensitivity=sensitivity)
        if not run.completed:
            raise SimulationError(run.message)
        return run

    def active(self, run: Trajectory | KernelRun) -> np.ndarray:
        """States in the periodicity condition: not cyclic, changed by some visited mode."""
        kernel_run = isinstance(run, KernelRun)
        visited = run.visited_modes() if kernel_run else {seg.mode for seg in run.segments}
        moving = np.zeros(self.model.n, dtype=bool)
        for m in visited:
            rows = self._moving.get(m)
            if rows is None:
                rows = self._moving[m] = np.any(self.model.modes[m].M[: self.model.n] != 0,
                                                axis=1)
            moving |= rows
        # States that only resets change count too.
        if kernel_run:
            moving |= run.reset_moves()
        else:
            for tr in run.transitions:
                moving |= tr.state_after != tr.state_before
        return moving & ~self.cyclic

    def sequence_step(self, x: np.ndarray, mode: int, transitions: Sequence[Transition],
                      phases: Sequence[float], n: int = 1) -> np.ndarray:
        """A start on the orbit with the guess's sequence of transitions, without a search.

        For a guess that carries the structure of the orbit expected (a sweep's
        previous point: its transitions, and their phases in the ``n`` periods), Newton
        on the fixed-sequence system of :mod:`.sequence` (start state and event
        times as unknowns, one exponential per segment) moves ``x`` onto that
        orbit; if it still exists, the first period map only confirms it.
        An orbit in one mode is the special case of no transitions: the mode's
        affine period map, solved in one step. If the system has no root
        nearby (the structure changed), ``x`` is returned as it was and Newton
        on the period map starts from it as from any guess.
        """
        if not self.jumps:
            return x
        rules = rules_of(self.model, mode, transitions)
        if rules is None:
            return x
        span = n * self.T
        times = self.t0 + np.asarray(phases, dtype=float) * span
        root = solve_sequence(self.model, x, mode, rules, times, self.t0, span,
                              self.options.h_max or max(self.T / 64.0, 1e-12), self.cyclic)
        if root is None:
            return x
        self.jumped = True
        return root[0]

    def residual(self, x: np.ndarray, run: Trajectory | KernelRun, act: np.ndarray) -> float:
        r = run.final_state[act] - x[act]
        return float(np.linalg.norm(r) / (1.0 + np.linalg.norm(x[act])))

    def newton(self, x: np.ndarray, mode: int, n: int, max_iter: int
               ) -> tuple[bool, np.ndarray, int, Trajectory | None, int, float]:
        """Newton on the period-n map; returns (ok, x, mode, run, iterations, residual)."""
        x = x.copy()
        history: list[float] = []
        run = None
        res = float("inf")
        # The numpy path tries to jump onto the orbit of the structure a map shows, when
        # that is not a structure already tried (a sweep point where a transition appears
        # or goes): a search-free solve instead of maps. A few tries at most.
        tried: set[tuple[str, ...]] = set()
        refresh = 3 if self.jumps else 0
        for it in range(1, max_iter + 1):
            try:
                run = self.map(x, mode, n, sensitivity=True)
            except SimulationError:
                return False, x, mode, None, it, float("inf")
            act = self.active(run)
            res = self.residual(x, run, act)
            if run.final_mode != mode:
                # The orbit's phase t0 lies in another mode: restart from the mapped point.
                x, mode = run.final_state.copy(), run.final_mode
                history.append(res)
                continue
            if res <= self.tol:
                return True, x, mode, run, it, res
            history.append(res)
            if len(history) >= 4 and res > 0.5 * min(history[:-3]):
                return False, x, mode, run, it, res  # not converging
            seq = tuple(tr.name for tr in run.transitions) if refresh else ()
            if refresh and seq not in tried:
                refresh -= 1
                tried.add(seq)
                span = n * self.T
                y = self.sequence_step(x, mode, run.transitions,
                                       [(tr.t - self.t0) / span for tr in run.transitions], n)
                if y is not x:
                    x = y
                    continue
            J = run.jacobian[np.ix_(act, act)] - np.eye(int(act.sum()))
            r = run.final_state[act] - x[act]
            dx = np.linalg.lstsq(J, -r, rcond=None)[0]
            if not np.all(np.isfinite(dx)):
                return False, x, mode, run, it, res
            x[act] += dx
            x[~act & ~self.cyclic] = run.final_state[~act & ~self.cyclic]
        return False, x, mode, run, max_iter, res


def steady_state(model: HybridModel, *, n_max: int = 8, tol: float = 1e-10,
                 guess: PeriodicOrbit | OrbitGuess | tuple[np.ndarray, str | int] | None = None,
                 warmup_periods: int = 2, max_periods: int = 400, max_newton: int = 12,
                 options: SimOptions | None = None, engine: str = "auto",
                 stats: bool = True) -> PeriodicOrbit:
    """Periodic steady state of a harmonically forced model.

    Parameters
    ----------
    model : HybridModel
        The numeric model (``CompiledModel.instantiate(params)``).
    n_max : int
        Largest ``n`` of a period-n orbit searched for.
    tol : float
        Relative residual ``|P^n(x) - x| / (1 + |x|)`` accepted as periodic.
    guess : PeriodicOrbit, OrbitGuess or (x0, mode), optional
        Start (continuation in a sweep); default: the model's initial state
        after ``warmup_periods`` forcing periods. A period-1 orbit or
        :class:`OrbitGuess` also gives the sequence of transitions expected: on
        the numpy path the start is first moved onto the orbit of that
        sequence (:mod:`pwsys.analysis.sequence`), which the first period map
        then only has to confirm (from rest, the warm-up's last period gives
        the sequence). An unstable orbit reached through such a start is not
        kept: the search runs again from the same start without them.
    max_periods : int
        Bound on plain integration when Newton does not converge.
    max_newton : int
        Bound on Newton iterations per attempt.
    engine : {"auto", "compiled", "numpy"}
        ``"compiled"``: the numba kernel (an error if the model is outside what
        it covers); ``"numpy"``: the reference implementation; ``"auto"``: the
        kernel where it applies, else numpy. ``orbit.engine`` says which ran.
    stats : bool
        False: the numpy path leaves ``orbit.outputs`` empty, for
        :func:`fill_statistics` to compute many orbits' statistics in one batch
        (a sweep's chunk); the other paths fill them anyway.

    Returns
    -------
    PeriodicOrbit
        ``converged`` is False (with ``message``) when no orbit is found.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, not '{engine}'")
    with single_threaded_blas():
        if model.smooth:
            from .smooth_periodic import smooth_steady_state

            if engine == "compiled":
                raise SimulationError("the compiled kernel needs linear modes: this model has "
                                      "non-linear (smoothed) modes")
            orbit = smooth_steady_state(model, n_max=n_max, tol=tol, guess=guess,
                                        warmup_periods=warmup_periods, max_periods=max_periods,
                                        max_newton=max_newton)
            orbit.engine = "smooth"
            return orbit
        return _steady_state(model, n_max, tol, guess, warmup_periods, max_periods,
                             max_newton, options or SimOptions(), _kernel_for(model, engine),
                             stats)


def _kernel_for(model: HybridModel, engine: str) -> CompiledModelKernel | None:
    """The compiled kernel for ``engine``, or None for the numpy path."""
    if engine == "numpy":
        return None
    reason = kernel_support(model)
    if reason is None:
        try:
            return CompiledModelKernel(model)
        except ImportError as exc:  # numba missing or broken on this platform
            reason = f"numba is not usable here ({exc})"
    if engine == "compiled":
        raise SimulationError(f"the compiled kernel does not cover this model: {reason} "
                              "(use engine 'auto' or 'numpy')")
    return None


def _steady_state(model: HybridModel, n_max: int, tol: float,
                  guess: PeriodicOrbit | OrbitGuess | tuple[np.ndarray, str | int] | None,
                  warmup_periods: int, max_periods: int, max_newton: int,
                  options: SimOptions, kernel: CompiledModelKernel | None = None,
                  stats: bool = True) -> PeriodicOrbit:
    args = (model, n_max, tol, guess, warmup_periods, max_periods, max_newton, options,
            kernel, stats)
    orbit, sh = _search(*args, jumps=kernel is None)
    if sh.jumped and orbit.converged and orbit.stable is False:
        # A jump onto the orbit of a structure seen (the warm-up's last period, the
        # guess's, a map's) lands on *an* orbit with that structure: where several
        # coexist it can be an unstable one that Newton and integration from the same
        # start would not reach. Such an orbit is not taken: the search runs again
        # from the same start without jumps (what the compiled kernel does).
        again, _ = _search(*args, jumps=False)
        again.iterations += orbit.iterations
        return again
    return orbit


def _search(model: HybridModel, n_max: int, tol: float,
            guess: PeriodicOrbit | OrbitGuess | tuple[np.ndarray, str | int] | None,
            warmup_periods: int, max_periods: int, max_newton: int,
            options: SimOptions, kernel: CompiledModelKernel | None, stats: bool,
            jumps: bool) -> tuple[PeriodicOrbit, _Shooter]:
    """The steady-state search; ``jumps``: starts moved onto the orbits of structures seen
    (:meth:`_Shooter.sequence_step`)."""
    T = forcing_period(model)
    t0 = model.t0
    sh = _Shooter(model, t0, T, tol, options, kernel)
    sh.stats = stats
    sh.jumps = jumps
    if isinstance(guess, PeriodicOrbit | OrbitGuess):
        x, m = guess.x0.copy(), model.mode_index(guess.mode0)
        warm = 0
        if guess.periods == 1:
            x = sh.sequence_step(x, m, *_structure(guess))
    elif guess is not None:
        x = np.asarray(guess[0], dtype=float).copy()
        m = model.mode_index(guess[1]) if isinstance(guess[1], str) else int(guess[1])
        warm = 0
    else:
        x, m, warm = model.initial_state.copy(), model.initial_mode, warmup_periods
    integrated = 0
    if warm:
        run = sh.map(x, m, warm, sensitivity=False)
        x, m = run.final_state.copy(), run.final_mode
        integrated += warm
        if jumps:
            # The warm-up's last period shows a structure: start on its orbit.
            start = t0 + (warm - 1) * T
            last = [tr for tr in run.transitions if tr.t > start]
            x = sh.sequence_step(x, m, last, [(tr.t - start) / T for tr in last])
    iterations = 0
    ok, xs, ms, run, it, res = sh.newton(x, m, 1, max_newton)
    iterations += it
    if ok:
        return _orbit(model, sh, xs, ms, 1, run, "shooting", iterations, integrated, res), sh
    # Plain integration with period-n detection; Newton is retried on candidates.
    strobe = [(x.copy(), m)]
    tried: set[tuple[int, int]] = set()
    while integrated < max_periods:
        run = sh.map(x, m, 1, sensitivity=False)
        x, m = run.final_state.copy(), run.final_mode
        integrated += 1
        strobe.append((x.copy(), m))
        act = ~model.cyclic
        for n in range(1, n_max + 1):
            if len(strobe) <= n:
                break
            xp, mp = strobe[-1 - n]
            if mp != m:
                continue
            gap = float(np.linalg.norm(x[act] - xp[act]) / (1 + np.linalg.norm(x[act])))
            if gap <= tol:
                final = sh.map(x, m, n, sensitivity=True)
                a = sh.active(final)
                res = sh.residual(x, final, a)
                return _orbit(model, sh, x, m, n, final, "integration", iterations,
                              integrated, res), sh
            bucket = (n, int(np.floor(np.log10(max(gap, 1e-300)))))
            if gap <= 1e-4 and bucket not in tried:
                tried.add(bucket)
                ok, xs, ms, nrun, it, res = sh.newton(x, m, n, max_newton)
                iterations += it
                if ok:
                    return _orbit(model, sh, xs, ms, n, nrun, "shooting", iterations,
                                  integrated, res), sh
    last = sh.map(x, m, 1, sensitivity=False)
    orbit = _orbit(model, sh, x, m, None, last, "none", iterations, integrated, float("nan"))
    orbit.message = (f"no periodic orbit with period up to {n_max} forcing periods found "
                     f"within {max_periods} periods (statistics are of the last period)")
    return orbit, sh


def _orbit(model: HybridModel, sh: _Shooter, x: np.ndarray, m: int, n: int | None,
           run: Trajectory, method: str, iterations: int, integrated: int, res: float
           ) -> PeriodicOrbit:
    if n is not None and n > 1:
        # A period-n solution may be a shorter orbit: report the least period.
        for d in range(1, n):
            if n % d:
                continue
            short = sh.map(x, m, d, sensitivity=True)
            if short.final_mode == m and sh.residual(x, short, sh.active(short)) <= sh.tol:
                n, run = d, short
                break
    span = (n or 1) * sh.T
    if isinstance(run, KernelRun):
        table = sh.kernel.stats(run, sh.t0, sh.t0 + span)
        names = list(model.state_names) + list(model.output_names)
        stats = {name: OutputStats(*map(float, table[:, i])) for i, name in enumerate(names)}
    elif sh.stats:
        stats = segment_stats(model, run.segments, sh.t0, sh.t0 + span)
    else:
        stats = {}
    fractions = mode_fractions(model, run.segments, sh.t0, sh.t0 + span)
    act = sh.active(run)
    converged = method != "none"
    mults = np.zeros(0, dtype=complex)
    stable = None
    if converged and run.jacobian is not None:
        mults = np.linalg.eigvals(run.jacobian[np.ix_(act, act)]) if act.any() else mults
        order = np.argsort(-np.abs(mults))
        mults = mults[order]
        stable = bool(np.all(np.abs(mults) < 1.0)) if mults.size else True
    orbit = PeriodicOrbit(
        model=model.name, parameters=dict(model.parameters), converged=converged,
        method=method, forcing_period=sh.T, periods=n, t0=sh.t0, x0=x.copy(),
        mode0=model.mode_names[m], floquet_multipliers=mults, stable=stable, residual=res,
        iterations=iterations, periods_integrated=integrated,
        transitions=list(run.transitions), outputs=stats, mode_fraction=fractions,
        active_states=tuple(np.array(model.state_names)[act]),
        state_names=model.state_names, engine=_engine_name(sh), segments=list(run.segments))
    return orbit


def fill_statistics(pairs: Sequence[tuple[HybridModel, PeriodicOrbit]]) -> None:
    """Compute ``outputs`` of the orbits left without them (``stats=False``), in one batch.

    Parameters
    ----------
    pairs : sequence of (HybridModel, PeriodicOrbit)
        Each orbit with the model it was computed for; orbits that already
        have their statistics are left as they are.
    """
    todo = [(hm, orb) for hm, orb in pairs if not orb.outputs]
    items = [(hm, orb.segments, orb.t0, orb.t0 + (orb.periods or 1) * orb.forcing_period)
             for hm, orb in todo]
    for (_, orb), stats in zip(todo, segment_stats_many(items), strict=True):
        orb.outputs = stats


def _engine_name(sh: _Shooter) -> str:
    if sh.kernel is None:
        return "numpy"
    if sh.fallbacks == 0:
        return "compiled"
    return f"compiled ({sh.fallbacks} of {sh.maps} period maps by numpy)"

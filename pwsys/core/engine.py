"""The event-driven engine: exact flow between events, exact transitions at them."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SimulationError
from . import events, threads
from .flow import ModeFlow, mode_flow
from .model import DIRECTION_NAMES, EITHER, HybridModel, Mode, TransitionRule
from .smooth import simulate_smooth
from .threads import single_threaded_blas
from .trajectory import DeferredOutputsTrajectory, Segment, Trajectory, Transition

MAX_SAMPLES = 5e7


def _single_threaded() -> contextlib.AbstractContextManager:
    """:func:`single_threaded_blas`, or nothing if BLAS already runs one thread.

    A steady-state search wraps its many runs in the limit already (then the
    nested context is free); otherwise the limit is skipped where every BLAS
    library already uses one thread.
    """
    if threads._depth:
        return contextlib.nullcontext()
    ctl = getattr(threads, "_controller", None)
    try:
        if ctl and all(lc.num_threads == 1 for lc in ctl.lib_controllers
                                   if lc.user_api == "blas"):
            return contextlib.nullcontext()
    except Exception:  # noqa: BLE001 - a threadpoolctl change must not break a run
        pass
    return single_threaded_blas()


@dataclass(frozen=True)
class SimOptions:
    """Bounds and tolerances of a run.

    Attributes
    ----------
    max_events : int
        Stop (status ``"max_events"``) after this many transitions.
    max_iterations : int
        Most transitions allowed at one instant (event iteration); more is an
        event loop (status ``"event_loop"``).
    zeno_events : int
        Zeno behaviour is reported when this many consecutive transitions
        fall within ``zeno_window`` seconds, or when inter-event intervals
        shrink geometrically (see ``_Run._zeno``).
    zeno_window : float or None
        Default ``1e-9 * max(1, t_end - t0)``.
    max_wall : float or None
        Wall-clock bound of the run in seconds (status ``"timeout"``); None: no bound.
    h_max : float or None
        Upper bound of the event-search step (default ``(t_end - t0) / 64``,
        from the run's start, whenever a mode is entered; the step is also
        bounded by the fastest eigenvalue of each mode).
    """

    max_events: int = 1_000_000
    max_iterations: int = 32
    zeno_events: int = 20
    zeno_window: float | None = None
    h_max: float | None = None
    max_wall: float | None = 3600.0


class Observer:
    """Receives a run as it happens. Subclass and override what you need."""

    def on_start(self, model: HybridModel, t0: float, x0: np.ndarray, mode: str) -> None:
        """Called once before the first segment."""

    def on_samples(self, mode: str, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Samples of one segment (between two events) in one mode."""

    def on_transition(self, transition: Transition) -> None:
        """Called after every transition."""

    def on_progress(self, t: float, t_end: float) -> None:
        """Called after every segment with the current time."""

    def on_end(self, trajectory: Trajectory) -> None:
        """Called once with the finished trajectory."""


class ObserverGroup(Observer):
    """Forwards every call to several observers (e.g. a progress bar and a recorder)."""

    def __init__(self, *observers: Observer | None):
        self.observers = [o for o in observers if o is not None]

    def on_start(self, model: HybridModel, t0: float, x0: np.ndarray, mode: str) -> None:
        for o in self.observers:
            o.on_start(model, t0, x0, mode)

    def on_samples(self, mode: str, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        for o in self.observers:
            o.on_samples(mode, t, x, y)

    def on_transition(self, transition: Transition) -> None:
        for o in self.observers:
            o.on_transition(transition)

    def on_progress(self, t: float, t_end: float) -> None:
        for o in self.observers:
            o.on_progress(t, t_end)

    def on_end(self, trajectory: Trajectory) -> None:
        for o in self.observers:
            o.on_end(trajectory)


def sample_times(t0: float, t_end: float, dt_out: float | None) -> np.ndarray:
    """Uniform sample times ``t0 + k dt_out`` up to ``t_end`` (inclusive to rounding)."""
    if dt_out is None:
        dt_out = (t_end - t0) / 1000.0 if t_end > t0 else 1.0
    if not dt_out > 0:
        raise ValueError("dt_out must be positive")
    ratio = (t_end - t0) / dt_out
    if ratio > MAX_SAMPLES:
        raise ValueError(f"dt_out={dt_out:g} over {t_end - t0:g} s gives {ratio:.3g} samples "
                         f"(limit {MAX_SAMPLES:g})")
    count = int(np.floor(ratio * (1 + 1e-12) + 1e-9)) + 1
    # The last time may round just past t_end (0.1 * 3 > 0.3): clip it, or it is lost.
    return np.minimum(t0 + dt_out * np.arange(count), t_end)


def _holds(rule: TransitionRule, z: np.ndarray) -> bool:
    """Whether the condition of ``rule`` holds at ``z``.

    An affine condition is its rows (``rows @ z >= 0``, ``> 0`` where
    strict): one product instead of walking the expression.
    """
    rows = rule.condition_rows
    if rows is None:
        return bool(rule.condition(z))
    for v, strict in zip((rows @ z).tolist(), rule.condition_strict.tolist(), strict=True):
        if not (v > 0.0 if strict else v >= 0.0):
            return False
    return True


class _Run:
    """State of one simulation; :func:`simulate` is its public face."""

    def __init__(self, model: HybridModel, t_end: float, t_out: np.ndarray,
                 dt_out: float | None, options: SimOptions, observer: Observer | None,
                 sensitivity: bool = False):
        self.model = model
        self.t_end = t_end
        self.t_out = t_out
        self.dt_out = dt_out
        self.options = options
        self.observer = observer
        self.flows: dict[int, ModeFlow] = {}
        self.t_start = 0.0  # the run's start time, set by run()
        self.transitions: list[Transition] = []
        self.chunks_t: list[np.ndarray] = []
        self.chunks_x: list[np.ndarray] = []
        # Outputs per chunk, or (mode, augmented states) to evaluate them when read.
        self.chunks_y: list[np.ndarray | tuple[Mode, np.ndarray]] = []
        self.chunks_m: list[np.ndarray] = []
        self.next_sample = 0
        self.segments: list[Segment] = []
        self.jacobian: np.ndarray | None = np.eye(model.N) if sensitivity else None
        # The last crossing's saltation data, while immediate transitions may follow it.
        self._salt: tuple | None = None

    def flow(self, m: int, t0: float) -> ModeFlow:
        f = self.flows.get(m)
        if f is None:
            # The default bound is the run's span over 64 (SimOptions), not the time left
            # at the mode's first entry: every run of a shooting search (same t0, t_end)
            # then asks for the same step, and the mode's cached flow serves them all.
            h_max = self.options.h_max or max((self.t_end - self.t_start) / 64.0, 1e-12)
            f = self.flows[m] = mode_flow(self.model.modes[m], h_max)
        return f

    # ---------------------------------------------------------------- samples
    def emit_samples(self, m: int, t_a: float, z_a: np.ndarray, t_b: float,
                     closed: bool) -> None:
        """Exact samples of the segment ``[t_a, t_b)`` (``]`` if ``closed``)."""
        t_out = self.t_out
        i0 = self.next_sample
        i1 = int(np.searchsorted(t_out, t_b, side="right" if closed else "left"))
        if i1 <= i0:
            return
        ts = t_out[i0:i1]
        flow = self.flow(m, t_a)
        if self.dt_out is not None:
            Z = flow.sample(z_a, float(ts[0] - t_a), self.dt_out, len(ts))
        else:
            Z = np.array([flow.propagate(z_a, float(t - t_a)) for t in ts])
        Z[:, self.model.n:] = self.model.generator.states(ts)
        mode = self.model.modes[m]
        X = Z[:, : self.model.n]
        self.chunks_t.append(ts)
        self.chunks_x.append(X)
        self.chunks_m.append(np.full(len(ts), m, dtype=np.int32))
        self.next_sample = i1
        if self.observer is not None:
            Y = mode.outputs(Z)
            self.chunks_y.append(Y)
            self.observer.on_samples(mode.name, ts, X, Y)
        else:
            self.chunks_y.append((mode, Z))  # evaluated only if the outputs are read

    # ------------------------------------------------------------ transitions
    def choose(self, mode: Mode, crossings: list[events.Crossing]
               ) -> tuple[TransitionRule, events.Crossing, bool | None] | None:
        """The transition that fires among simultaneous crossings, by priority."""
        by_guard = {c.guard: c for c in crossings}
        for rule in mode.transitions:  # sorted by priority, then file order
            c = by_guard.get(rule.guard)
            if c is None or (rule.direction != EITHER and rule.direction != c.direction):
                continue
            if rule.condition is None:
                return rule, c, None
            if _holds(rule, c.z):
                return rule, c, True
        return None

    def segment(self, m: int, t_a: float, t_b: float, z_a: np.ndarray) -> None:
        """Record a piece of flow in one mode; advance the sensitivity along it."""
        if t_b <= t_a:
            return
        self.segments.append(Segment(float(t_a), float(t_b), m, z_a.copy()))
        if self.jacobian is not None:
            self.jacobian = self.flow(m, t_a).propagate(self.jacobian, t_b - t_a)

    def saltation(self, rule: TransitionRule, z_pre: np.ndarray, z_new: np.ndarray,
                  immediate: bool, t: float) -> None:
        """Chain the saltation matrix of a transition into the sensitivity.

        ``S = R + (f+ - R f-) grad(g)^T / (grad(g) . f-)``: the reset's Jacobian
        corrected for the shift of the event time with the state. Transitions that
        follow a crossing at the same instant share its time shift (one saltation
        with the combined reset); an immediate transition at the start keeps ``S = R``.
        """
        if self.jacobian is None:
            return
        N = self.model.N
        R = rule.reset if rule.reset is not None else np.eye(N)
        dst = self.model.modes[rule.target]
        pend = self._salt
        if immediate and pend is not None and pend[0] == t:
            # More transitions at the instant of a crossing: one saltation for the chain,
            # with the combined reset and the vector field of the mode finally entered.
            _, J0, R_acc, f_minus, g, rate = pend
            R_acc = R @ R_acc
            S = R_acc.copy()
            if rate != 0.0:
                S += np.outer(dst.M @ z_new - R_acc @ f_minus, g) / rate
            self._salt = (t, J0, R_acc, f_minus, g, rate)
            self.jacobian = S @ J0
            return
        S = R.copy()
        self._salt = None
        if not immediate:
            src = self.model.modes[rule.source]
            g = src.guards[rule.guard].row
            f_minus = src.M @ z_pre
            rate = float(g @ f_minus)
            if rate != 0.0:
                S += np.outer(dst.M @ z_new - R @ f_minus, g) / rate
            self._salt = (t, self.jacobian, R, f_minus, g, rate)
        self.jacobian = S @ self.jacobian

    def fire(self, rule: TransitionRule, t: float, z: np.ndarray, immediate: bool,
             cond: bool | None, inputs: np.ndarray | None = None) -> np.ndarray:
        """Take transition ``rule`` at ``t`` from ``z``; ``inputs``: the generator state at
        ``t`` if the caller has it."""
        model = self.model
        source = model.modes[rule.source]
        z_new = rule.reset @ z if rule.reset is not None else z.copy()
        z_new[model.n:] = model.generator.state(t) if inputs is None else inputs
        self.saltation(rule, z, z_new, immediate, t)
        if not np.isfinite(z_new).all():
            raise SimulationError(f"state is not finite after transition {rule.name} "
                                  f"at t={t:.12g}")
        guard = source.guards[rule.guard]
        tr = Transition(
            t=float(t), source=source.name, target=model.modes[rule.target].name, name=rule.name,
            guard=guard.text, direction=DIRECTION_NAMES[rule.direction],
            guard_value=float(guard.row @ z), condition=rule.condition_text,
            condition_value=cond, state_before=z[: model.n].copy(),
            state_after=z_new[: model.n].copy(), immediate=immediate)
        self.transitions.append(tr)
        if self.observer is not None:
            self.observer.on_transition(tr)
        return z_new

    @staticmethod
    def same_surface(mode: Mode, crossed: tuple[np.ndarray, int], signs: np.ndarray,
                     at_zero: np.ndarray) -> None:
        """A guard of the new mode on the surface just crossed is already past it.

        The crossing that fired the transition must not fire again in the new
        mode (it would bounce back and forth at one instant): a guard with the
        same row (or its negative) that is still at zero takes the
        post-crossing sign.
        """
        row, direction = crossed
        norm = float(np.linalg.norm(row))
        for i, g in enumerate(mode.guards):
            if not at_zero[i]:
                continue
            with np.errstate(over="ignore", invalid="ignore"):
                dot = float(g.row @ row)
            # The same surface: a parallel row (a scaled or negated copy of the guard).
            if abs(dot) >= (1 - 1e-12) * norm * float(np.linalg.norm(g.row)) and dot != 0:
                signs[i], at_zero[i] = float(direction * np.sign(dot)), False

    def immediate(self, m: int, t: float, z: np.ndarray, signs: np.ndarray,
                  at_zero: np.ndarray, initial: bool) -> tuple[TransitionRule, bool | None] | None:
        """A transition whose guard sits at zero on entry and points out.

        At the initial state, a directional guard already beyond zero on its
        firing side fires too: the state given lies outside the mode.
        """
        mode = self.model.modes[m]
        for rule in mode.transitions:
            i = rule.guard
            beyond = initial and rule.direction != EITHER
            if not (at_zero[i] or beyond) or signs[i] == 0:
                continue
            if rule.direction != EITHER and rule.direction != signs[i]:
                continue
            if rule.condition is None:
                return rule, None
            if _holds(rule, z):
                return rule, True
        return None

    # -------------------------------------------------------------------- run
    def run(self, t0: float, x0: np.ndarray, m: int) -> Trajectory:
        model, opts = self.model, self.options
        self.t_start = t0
        z = model.augment(t0, x0)
        t = t0
        if self.observer is not None:
            self.observer.on_start(model, t0, z[: model.n].copy(), model.modes[m].name)
        status, message = "completed", ""
        same_instant = 0
        zeno_window = opts.zeno_window or 1e-9 * max(1.0, self.t_end - t0)
        override: dict[int, float] = {}
        entering = True
        initial = True
        crossed: tuple[np.ndarray, int] | None = None  # guard row and direction just crossed
        back: tuple[int, float, tuple[np.ndarray, int]] | None = None  # mode left, when, how
        deadline = None if opts.max_wall is None else time.monotonic() + opts.max_wall
        while True:
            flow = self.flow(m, t)
            mode = model.modes[m]
            signs, at_zero = events.entry_signs(flow, z, t)
            for i, s in override.items():
                signs[i], at_zero[i] = s, False
            override = {}
            if crossed is not None:
                self.same_surface(mode, crossed, signs, at_zero)
                crossed = None
            fired = self.immediate(m, t, z, signs, at_zero, initial) if entering else None
            initial = False
            if fired is not None:
                rule, cond = fired
                z = self.fire(rule, t, z, True, cond)
                if back is not None and back[0] == rule.target and back[1] == t:
                    # Straight back into the mode just left (a grazing stop: stick entered
                    # and left at once): its crossing is past, so it goes on from here.
                    crossed = back[2]
                back = None
                m = rule.target
                same_instant += 1
            else:
                wanted = [set() for _ in mode.guards]
                for rule in mode.transitions:
                    wanted[rule.guard].add(rule.direction if rule.direction != EITHER else 1)
                    if rule.direction == EITHER:
                        wanted[rule.guard].add(-1)
                offsets = np.where(at_zero, flow.ladder[: flow.n_guards] @ z, 0.0)
                try:
                    with np.errstate(over="ignore", invalid="ignore"):
                        found = events.search(flow, t, z, self.t_end, signs, wanted, offsets,
                                              deadline)
                except SimulationError as exc:
                    status, message = "diverged", str(exc)
                    break
                except events.Deadline as stop:
                    self.emit_samples(m, t, z, stop.t, closed=True)
                    self.segment(m, t, stop.t, z)
                    z = flow.propagate(z, stop.t - t)
                    z[model.n:] = model.generator.state(stop.t)
                    t = stop.t
                    status = "timeout"
                    message = (f"stopped at t={t:.12g} after the wall-clock bound of "
                               f"{opts.max_wall:g} s (raise max_wall to go on)")
                    break
                if found is None:
                    with np.errstate(over="ignore", invalid="ignore"):
                        z_end = flow.propagate(z, self.t_end - t)
                        z_end[model.n:] = model.generator.state(self.t_end)
                        self.emit_samples(m, t, z, self.t_end, closed=True)
                    self.segment(m, t, self.t_end, z)
                    t, z = self.t_end, z_end
                    if not np.isfinite(z).all():
                        status = "diverged"
                        message = (f"the state is not finite at t={t:.12g}: the flow of mode "
                                   f"{model.modes[m].name} diverges")
                    break
                t_ev = found[0].t
                self.emit_samples(m, t, z, t_ev, closed=False)
                self.segment(m, t, t_ev, z)
                choice = self.choose(mode, found)
                if choice is None:
                    # Crossings no transition accepts: carry on in this mode past them.
                    z = found[0].z.copy()
                    z[model.n:] = model.generator.state(t_ev)
                    same_instant = same_instant + 1 if t_ev == t else 0
                    t = t_ev
                    override = {c.guard: float(c.direction) for c in found}
                    entering = False
                    if same_instant > opts.max_iterations:
                        status, message = self._stuck(t, zeno_window)
                        break
                    continue
                rule, crossing, cond = choice
                z_pre = crossing.z.copy()
                inputs = model.generator.state(t_ev)
                z_pre[model.n:] = inputs
                same_instant = same_instant + 1 if t_ev == t else 1
                t = t_ev
                z = self.fire(rule, t, z_pre, False, cond, inputs)
                crossed = (mode.guards[crossing.guard].row, crossing.direction)
                back = (m, t, crossed)
                m = rule.target
            entering = True
            if self.observer is not None:
                self.observer.on_progress(t, self.t_end)
            if same_instant > opts.max_iterations:
                status, message = self._stuck(t, zeno_window)
                break
            n_tr = len(self.transitions)
            if deadline is not None and time.monotonic() > deadline:
                status = "timeout"
                message = (f"stopped at t={t:.12g} after the wall-clock bound of "
                           f"{opts.max_wall:g} s (raise max_wall to go on)")
                break
            if n_tr >= opts.max_events:
                status = "max_events"
                message = (f"stopped after max_events={opts.max_events} transitions at "
                           f"t={t:.12g} (raise max_events to go on)")
                break
            zeno = self._zeno(zeno_window)
            if zeno:
                status, message = "zeno", zeno
                break
        if status != "completed":
            # Keep every sample up to where the run stopped; nothing is lost.
            self.emit_samples(m, t, z, t, closed=True)
        return self.result(t, z, m, status, message)

    def _cycle(self, k: int) -> str:
        if k == 0 or not self.transitions:
            return "(crossings no transition accepts)"
        recent = self.transitions[-k:]
        names = [recent[0].source] + [tr.target for tr in recent]
        cycle = []
        for name in names:
            if name in cycle:
                break
            cycle.append(name)
        guards = sorted({f"'{tr.guard}'" for tr in recent})
        return " -> ".join(cycle + [cycle[0]]) + f" (guards {', '.join(guards)})"

    def _zeno(self, window: float) -> str:
        """A message if the recent transitions accumulate (Zeno), else ''.

        Two signs: ``zeno_events`` transitions at several distinct times
        within ``window``; or ten successive inter-event intervals each
        shorter than the last, the last one below ``1e-6`` of the run length
        — a geometric accumulation, whose limit is extrapolated.
        """
        tr = self.transitions
        k = self.options.zeno_events
        if len(tr) >= k and tr[-1].t - tr[-k].t <= window and len({x.t for x in tr[-k:]}) >= 5:
            return self._zeno_message(k, tr[-1].t)
        if len(tr) < 12:
            return ""
        # Plain floats: twelve numbers, checked after every transition.
        times = [x.t for x in tr[-12:]]
        gaps = [b - a for a, b in zip(times[:-1], times[1:], strict=True)]
        if min(gaps) <= 0:
            return ""
        ratios = [b / a for a, b in zip(gaps[:-1], gaps[1:], strict=True)]
        span = max(1.0, self.t_end - tr[0].t)
        if max(ratios) < 0.995 and gaps[-1] < 1e-6 * span:
            r = max(ratios)
            limit = times[-1] + gaps[-1] * r / (1 - r)
            return self._zeno_message(12, limit)
        return ""

    def _stuck(self, t: float, window: float) -> tuple[str, str]:
        """Many transitions at one instant: the limit of a Zeno run, or a plain event loop."""
        k = self.options.zeno_events + self.options.max_iterations
        recent = self.transitions[-k:]
        distinct = len({tr.t for tr in recent})
        if distinct >= 5 and recent[-1].t - recent[0].t <= window:
            return "zeno", self._zeno_message(len(recent), recent[-1].t)
        return "event_loop", self._loop_message(t)

    def _loop_message(self, t: float) -> str:
        k = min(len(self.transitions), self.options.max_iterations)
        return (f"event loop at t={t:.12g}: more than {self.options.max_iterations} transitions "
                f"at one instant, cycling {self._cycle(k)}; the modes enter and leave each "
                "other at once (chattering / sliding motion the model does not describe)")

    def _zeno_message(self, k: int, limit: float) -> str:
        tr = self.transitions
        return (f"Zeno behaviour: transitions accumulate at t={limit:.12g} (last {k} within "
                f"{tr[-1].t - tr[-k].t:.3g} s, the last at t={tr[-1].t:.12g}), cycling "
                f"{self._cycle(k)}")

    def result(self, t: float, z: np.ndarray, m: int, status: str, message: str) -> Trajectory:
        model = self.model
        n_out = len(model.output_names)
        chunks_y = self.chunks_y

        def outputs() -> np.ndarray:
            if not chunks_y:
                return np.zeros((0, n_out))
            with np.errstate(over="ignore", invalid="ignore"):  # as at the end of a run
                return np.vstack([c if isinstance(c, np.ndarray) else c[0].outputs(c[1])
                                  for c in chunks_y])

        if self.chunks_t:
            T = np.concatenate(self.chunks_t)
            X = np.vstack(self.chunks_x)
            Mo = np.concatenate(self.chunks_m)
        else:
            T, X = np.zeros(0), np.zeros((0, model.n))
            Mo = np.zeros(0, dtype=np.int32)
        traj = DeferredOutputsTrajectory(
            outputs=outputs,
            state_names=model.state_names, output_names=model.output_names,
            mode_names=model.mode_names, t=T, x=X, y=None, mode=Mo,
            transitions=self.transitions, status=status, message=message,
            final_time=t, final_state=z[: model.n].copy(), final_mode=m,
            parameters=dict(model.parameters), segments=self.segments,
            jacobian=None if self.jacobian is None else self.jacobian[: model.n, : model.n])
        if self.observer is not None:
            self.observer.on_end(traj)
        return traj


def simulate(model: HybridModel, t_end: float, *, dt_out: float | None = None,
             t_out: np.ndarray | None = None, x0: np.ndarray | None = None,
             mode: str | int | None = None, t0: float | None = None,
             options: SimOptions | None = None,
             observer: Observer | None = None, sensitivity: bool = False) -> Trajectory:
    """Simulate a hybrid model exactly from ``t0`` to ``t_end``.

    Parameters
    ----------
    model : HybridModel
        The numeric model (``pwsys.load(...).instantiate(...)``).
    t_end : float
        End time (s).
    dt_out : float, optional
        Uniform output step; default ``(t_end - t0) / 1000``.
    t_out : array, optional
        Explicit sample times instead of ``dt_out`` (sorted, within ``[t0, t_end]``).
    x0, mode, t0 : optional
        Initial state, mode (name or index) and time; default the model's.
    options : SimOptions, optional
        Event bounds and tolerances.
    observer : Observer, optional
        Receives samples and transitions as they happen.
    sensitivity : bool
        Also compute ``trajectory.jacobian = d x(t_end) / d x(t0)``: the product
        of the mode exponentials and the saltation matrices of the transitions.

    Returns
    -------
    Trajectory
        Exact samples and every transition. ``status`` says whether the run
        completed or stopped at an event loop, Zeno behaviour or ``max_events``.
    """
    options = options or SimOptions()
    t0 = model.t0 if t0 is None else float(t0)
    x0 = model.initial_state if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (model.n,):
        raise ValueError(f"x0 must have {model.n} entries ({', '.join(model.state_names)})")
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0 must be finite")
    m = model.initial_mode if mode is None else (
        model.mode_index(mode) if isinstance(mode, str) else int(mode))
    if not np.isfinite(t_end) or t_end < t0:
        raise ValueError(f"t_end ({t_end}) must be finite and >= t0 ({t0})")
    if t_out is None:
        times = sample_times(t0, t_end, dt_out)
        uniform = dt_out if dt_out is not None else (times[1] - times[0] if len(times) > 1
                                                     else None)
    else:
        times = np.asarray(t_out, dtype=float)
        if np.any(np.diff(times) < 0) or (times.size and (times[0] < t0 or times[-1] > t_end)):
            raise ValueError("t_out must be sorted and lie within [t0, t_end]")
        uniform = None
    if model.modes[m].nonlinear:
        if sensitivity:
            raise ValueError("sensitivity is only available for linear modes")
        traj = simulate_smooth(model, float(t_end), times, x0, t0, m,
                               max_wall=options.max_wall)
        if observer is not None:
            observer.on_start(model, t0, x0.copy(), model.modes[m].name)
            observer.on_samples(model.modes[m].name, traj.t, traj.x, traj.y)
            observer.on_end(traj)
        return traj
    run = _Run(model, float(t_end), times, uniform, options, observer, sensitivity)
    with _single_threaded():
        return run.run(t0, x0, m)

"""``simulate``: a run with its samples and outputs, on the kernel (or solve_ivp).

The kernel records the run as segments of exact flow and transitions; the
samples are taken from the segments (:func:`pwsys.core.kernel.sample_states`)
and the outputs from the samples. A sample at an event time belongs to the
mode entered there (segments are ``[t_a, t_b)``); samples at the time the run
ended take its final state.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np

from . import kernel
from .engine import Chunk, Runner, transitions_of
from .numeric import ModelLike, NumericModel, exploring, numeric_model
from .observer import Observer
from .options import MAX_SAMPLES, SimOptions
from .smooth import simulate_smooth
from .trajectory import Trajectory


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


class _Samples:
    """Fills the samples chunk by chunk as the run goes, and tells the observer."""

    def __init__(self, model: NumericModel, pm: tuple, times: np.ndarray,
                 observer: Observer | None, t_end: float):
        self.model = model
        self.pm = pm
        self.times = times
        self.observer = observer
        self.t_end = t_end
        N = model.N
        self.Z = np.empty((len(times), N))
        self.mode = np.zeros(len(times), dtype=np.int32)
        self.Y = np.empty((len(times), len(model.structure.signal_names)))
        self.next = 0

    def take(self, chunk: Chunk) -> None:
        i0 = self.next
        i1 = kernel.sample_states(self.pm, chunk.seg_t, chunk.seg_mode, chunk.seg_z,
                                  len(chunk.seg_t), self.times, i0, self.Z)
        # The segment of every new sample, then the signals mode by mode.
        ends = np.searchsorted(self.times, chunk.seg_t[:, 1], side="left").clip(i0, i1)
        # (A call may record no segment: transitions at one instant, an event loop at t0.)
        starts = np.concatenate(([i0], ends[:-1])) if len(ends) else ends
        for s, (a, b) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
            self.mode[a:b] = chunk.seg_mode[s]
        self._signals(i0, i1)
        self.next = i1
        obs = self.observer
        if obs is None:
            return
        names = self.model.mode_names
        n = self.model.n
        trs = transitions_of(self.model, chunk.tr_t, chunk.tr_rule, chunk.tr_imm, chunk.tr_zb,
                             chunk.tr_za)
        seg = 0
        for k, tr in enumerate(trs):
            while seg < int(chunk.tr_seg[k]):
                self._emit(obs, names[int(chunk.seg_mode[seg])], starts[seg], ends[seg], n)
                seg += 1
            obs.on_transition(tr)
        while seg < len(chunk.seg_t):
            self._emit(obs, names[int(chunk.seg_mode[seg])], starts[seg], ends[seg], n)
            seg += 1
        obs.on_progress(chunk.time, self.t_end)

    def finish(self, t: float, z: np.ndarray, m: int) -> int:
        """Samples at the time the run ended take its final state; returns the count kept."""
        i0 = self.next
        i1 = int(np.searchsorted(self.times, t, side="right"))
        if i1 > i0:
            self.Z[i0:i1] = z
            self.mode[i0:i1] = m
            self._signals(i0, i1)
            if self.observer is not None:
                self._emit(self.observer, self.model.mode_names[m], i0, i1, self.model.n)
        self.next = max(i0, i1)
        return self.next

    def _signals(self, i0: int, i1: int) -> None:
        if i1 <= i0:
            return
        modes = self.mode[i0:i1]
        for m in np.unique(modes).tolist():
            sel = np.flatnonzero(modes == m) + i0
            self.Y[sel] = self.model.signals(m, self.Z[sel])

    def _emit(self, obs: Observer, mode: str, a: int, b: int, n: int) -> None:
        if b > a:
            obs.on_samples(mode, self.times[a:b], self.Z[a:b, :n].copy(),
                           self.Y[a:b, n:].copy())


def _with_event_samples(model: NumericModel, rec, t: np.ndarray, Z: np.ndarray,
                        Y: np.ndarray, mode: np.ndarray) -> tuple:
    """The samples with both sides of every transition inserted at its time: the left
    limit, then the right limit, then a regular sample at that time (if any)."""
    st = model.structure
    k = len(rec.tr_t)
    src = st.rule_source[rec.tr_rule].astype(mode.dtype)
    dst = st.rule_target[rec.tr_rule].astype(mode.dtype)
    ev_t = np.repeat(rec.tr_t, 2)
    ev_Z = np.empty((2 * k, model.N))
    ev_Z[0::2], ev_Z[1::2] = rec.tr_zb, rec.tr_za
    ev_mode = np.empty(2 * k, dtype=mode.dtype)
    ev_mode[0::2], ev_mode[1::2] = src, dst
    ev_Y = np.empty((2 * k, Y.shape[1]))
    for m in np.unique(ev_mode).tolist():
        sel = ev_mode == m
        ev_Y[sel] = model.signals(m, ev_Z[sel])
    side = np.r_[np.tile([0, 1], k), np.full(len(t), 2)]
    order = np.lexsort((side, np.r_[ev_t, t]))  # by time, then left, right, regular
    return (np.r_[ev_t, t][order], np.vstack([ev_Z, Z])[order], np.vstack([ev_Y, Y])[order],
            np.r_[ev_mode, mode][order])


def simulate(model: ModelLike, t_end: float, *,
             params: Mapping[str, float | str] | None = None, dt_out: float | None = None,
             t_out: np.ndarray | None = None,
             x0: np.ndarray | Mapping[str, float] | None = None,
             mode: str | int | None = None, t0: float | None = None,
             options: SimOptions | None = None, observer: Observer | None = None,
             sensitivity: bool = False, event_samples: bool = False) -> Trajectory:
    """Simulate a model exactly from ``t0`` to ``t_end``.

    Parameters
    ----------
    model : model from ``pwsys.load``, or NumericModel
        The model; a NumericModel must hold one parameter set.
    t_end : float
        End time (s).
    params : mapping, optional
        Parameter overrides of a loaded model (numbers or expressions of other
        parameters, ``{"I2": "0.1*I1"}``).
    dt_out : float, optional
        Uniform output step; default ``(t_end - t0) / 1000``.
    t_out : array, optional
        Explicit sample times instead of ``dt_out`` (sorted, within ``[t0, t_end]``).
    x0, mode, t0 : optional
        Initial state (in the model's state order, or a map name -> value as in the
        JSON documents), mode (name or index) and time; default the model's.
    options : SimOptions, optional
        Event bounds and tolerances.
    observer : Observer, optional
        Receives samples and transitions as they happen.
    sensitivity : bool
        Also compute ``trajectory.jacobian = d x(t_end) / d x(t0)``: the product
        of the mode exponentials and the saltation matrices of the transitions.
    event_samples : bool
        Also sample both sides of every transition: at its time, the left limit (the
        state before the reset, in the mode left) and the right limit (after, in the
        mode entered), so that plots show the corners and jumps (linear models).

    Returns
    -------
    Trajectory
        Exact samples and every transition. ``status`` says whether the run
        completed or stopped at an event loop, Zeno behaviour, ``max_events``,
        ``max_wall`` or a diverging flow; everything up to that point is kept.
    """
    run = functools.partial(_simulate, model, t_end, params=params, dt_out=dt_out,
                            t_out=t_out, x0=x0, mode=mode, t0=t0, options=options,
                            sensitivity=sensitivity, event_samples=event_samples)
    if observer is not None and not getattr(model, "complete", True):
        # The combinations the run reaches are generated before the observer sees it,
        # so that it sees one run.
        exploring(model, lambda: run(observer=None))
    return exploring(model, lambda: run(observer=observer))


def _simulate(model: ModelLike, t_end: float, *, params: Mapping[str, float | str] | None,
              dt_out: float | None, t_out: np.ndarray | None,
              x0: np.ndarray | Mapping[str, float] | None, mode: str | int | None,
              t0: float | None, options: SimOptions | None, observer: Observer | None,
              sensitivity: bool, event_samples: bool) -> Trajectory:
    model = numeric_model(model, params)
    st = model.structure
    options = options or SimOptions()
    t0 = st.t0 if t0 is None else float(t0)
    if isinstance(x0, Mapping):  # name -> value, as states are in the JSON documents
        missing = sorted(set(st.state_names) - set(x0))
        extra = sorted(set(x0) - set(st.state_names))
        if missing or extra:
            raise ValueError(f"x0 names {', '.join(st.state_names)}"
                             + (f"; missing {', '.join(missing)}" if missing else "")
                             + (f"; unknown {', '.join(extra)}" if extra else ""))
        x0 = [x0[name] for name in st.state_names]
    x0 = model.x0[0].copy() if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (st.n,):
        raise ValueError(f"x0 must have {st.n} entries ({', '.join(st.state_names)})")
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0 must be finite")
    m = st.initial_mode if mode is None else st.mode_index(mode)
    if not np.isfinite(t_end) or t_end < t0:
        raise ValueError(f"t_end ({t_end}) must be finite and >= t0 ({t0})")
    t_end = float(t_end)
    if t_out is None:
        times = sample_times(t0, t_end, dt_out)
    else:
        times = np.asarray(t_out, dtype=float).ravel()
        if np.any(np.diff(times) < 0) or (times.size and (times[0] < t0 or times[-1] > t_end)):
            raise ValueError("t_out must be sorted and lie within [t0, t_end]")
    if st.smooth:
        if sensitivity:
            raise ValueError("sensitivity is only available for linear modes")
        traj = simulate_smooth(model, t_end, times, x0, t0, m, max_wall=options.max_wall)
        if observer is not None:
            observer.on_start(model, t0, x0.copy(), st.mode_names[m])
            observer.on_samples(st.mode_names[m], traj.t, traj.x, traj.y)
            observer.on_end(traj)
        return traj
    runner = Runner(model, options)
    samples = _Samples(model, runner.pm, times, observer, t_end)
    if observer is not None:
        observer.on_start(model, t0, x0.copy(), st.mode_names[m])
    rec = runner.run(t0, t_end, x0, m, sensitivity=sensitivity, listener=samples.take)
    kept = samples.finish(rec.final_time, rec.final_z, rec.final_mode)
    n = st.n
    t_s, Z_s, Y_s, mode_s = times[:kept], samples.Z[:kept], samples.Y[:kept], samples.mode[:kept]
    if event_samples and len(rec.tr_t):
        t_s, Z_s, Y_s, mode_s = _with_event_samples(model, rec, t_s, Z_s, Y_s, mode_s)
    traj = Trajectory(
        state_names=st.state_names, output_names=st.output_names, mode_names=st.mode_names,
        t=t_s.copy(), x=Z_s[:, :n].copy(), y=Y_s[:, n:].copy(),
        mode=mode_s.copy(), transitions=rec.transitions, status=rec.status,
        message=rec.message, final_time=rec.final_time, final_state=rec.final_state,
        final_mode=rec.final_mode, parameters=model.parameter_values(),
        segments=rec.segments,
        jacobian=None if rec.jacobian is None else rec.jacobian[:n, :n].copy(),
        units=dict(st.units), zeno_time=rec.zeno_time, regions=dict(st.regions))
    if observer is not None:
        observer.on_end(traj)
    return traj

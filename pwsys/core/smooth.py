"""Non-linear (smoothed) modes: numerical integration with scipy's ``solve_ivp``.

The exact engine needs linear modes. A smoothed friction model (``Tf = Tsf
tanh(sigma v)``, Duan & Singh 2006 eqs 14-16) is one non-linear mode, integrated
here with LSODA by default (stiff where the smoothing makes the flow stiff) or any
``solve_ivp`` method (the paper's: RK45); the result is the same :class:`Trajectory`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .numeric import NumericModel
from .program import Bound
from .trajectory import Trajectory

# LSODA: explicit where the flow is not stiff, implicit where smoothing makes it stiff.
DEFAULTS: dict[str, Any] = {"method": "LSODA", "rtol": 1e-8, "atol": 1e-10}


class _WallClock(Exception):
    pass


def solver_options(model: NumericModel, **overrides: Any) -> dict[str, Any]:
    """``solve_ivp`` options: the defaults, then the model's ``solver:``, then ``overrides``."""
    opts = dict(DEFAULTS)
    opts.update(model.structure.solver)
    opts.update({k: v for k, v in overrides.items() if v is not None})
    return opts


def vector_field(model: NumericModel, mode: int
                 ) -> tuple[Callable[[float, np.ndarray], np.ndarray],
                            Callable[[float, np.ndarray], np.ndarray]]:
    """``x' = f(t, x)`` of a non-linear mode and its Jacobian ``df/dx``."""
    st = model.structure
    n, N = st.n, st.N
    lin = model.M[0, mode, :n].copy()
    p = model.parameters[0]
    terms = st.nonlinear_terms[mode]
    jac_terms = st.nonlinear_jac[mode]

    def z_at(t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x, model.generator(t)])

    def f(t: float, x: np.ndarray) -> np.ndarray:
        z = z_at(t, x)
        out = lin @ z
        env = Bound(z, p, N)
        for i, prog in terms:
            out[i] += prog(env)
        return out

    def jac(t: float, x: np.ndarray) -> np.ndarray:
        z = z_at(t, x)
        J = lin[:, :n].copy()
        env = Bound(z, p, N)
        for i, j, prog in jac_terms:
            J[i, j] += prog(env)
        return J

    return f, jac


def integrate(model: NumericModel, mode: int, t0: float, t1: float, x0: np.ndarray, *,
              t_eval: np.ndarray | None = None, dense: bool = False,
              max_wall: float | None = None, **overrides: Any) -> Any:
    """One ``solve_ivp`` run of a non-linear mode; returns scipy's result object.

    Raises
    ------
    TimeoutError
        If ``max_wall`` seconds pass.
    """
    f, jac = vector_field(model, mode)
    deadline = None if max_wall is None else time.monotonic() + max_wall
    calls = [0]

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if deadline is not None and calls[0] % 256 == 0 and time.monotonic() > deadline:
            raise _WallClock
        return f(t, x)

    from scipy.integrate import solve_ivp  # (here: only smoothed models need scipy)

    opts = solver_options(model, **overrides)
    if opts["method"] in ("Radau", "BDF", "LSODA"):
        opts["jac"] = jac
    try:
        sol = solve_ivp(fun, (t0, t1), np.asarray(x0, dtype=float), t_eval=t_eval,
                        dense_output=dense, **opts)
    except _WallClock:
        raise TimeoutError(f"solve_ivp stopped after the wall-clock bound of {max_wall:g} s"
                           ) from None
    sol.calls = calls[0]
    return sol


def simulate_smooth(model: NumericModel, t_end: float, times: np.ndarray, x0: np.ndarray,
                    t0: float, mode: int, max_wall: float | None = None,
                    **overrides: Any) -> Trajectory:
    """Integrate a non-linear mode from ``t0`` to ``t_end``, sampled at ``times``."""
    st = model.structure
    status, message = "completed", ""
    try:
        sol = integrate(model, mode, t0, t_end, x0, t_eval=times, max_wall=max_wall,
                        **overrides)
        X = sol.y.T
        T = sol.t
        if not sol.success:
            status, message = "solver_failed", f"solve_ivp: {sol.message}"
        final = X[-1] if len(X) else x0
        t_fin = float(T[-1]) if len(T) else t0
        if status == "completed" and len(times) and times[-1] < t_end:
            tail = integrate(model, mode, float(times[-1]), t_end, X[-1], max_wall=max_wall,
                             **overrides)
            final, t_fin = tail.y[:, -1], t_end
        elif status == "completed" and not len(times):
            tail = integrate(model, mode, t0, t_end, x0, max_wall=max_wall, **overrides)
            final, t_fin = tail.y[:, -1], t_end
    except TimeoutError as exc:
        X, T = np.zeros((0, st.n)), np.zeros(0)
        final, t_fin = np.asarray(x0, dtype=float), t0
        status, message = "timeout", str(exc)
    Z = np.hstack([X, model.generator(T)]) if len(T) else np.zeros((0, st.N))
    Y = model.signals(mode, Z)[:, st.n:] if len(T) else np.zeros((0, len(st.output_names)))
    return Trajectory(
        state_names=st.state_names, output_names=st.output_names, mode_names=st.mode_names,
        t=T, x=X, y=Y, mode=np.full(len(T), mode, dtype=np.int32), transitions=[],
        status=status, message=message, final_time=t_fin,
        final_state=np.asarray(final, dtype=float).copy(), final_mode=mode,
        parameters=model.parameter_values(), units=dict(st.units))

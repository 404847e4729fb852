"""The shortcuts of the numpy path against independent references.

* numeric closures of expressions against sympy's own evaluation;
* ``CompiledModel.instantiate_many`` (one vectorised pass) against ``instantiate``;
* quadratic outputs as forms (``Mode.outputs_by_forms``) and affine conditions as
  rows against the expression closures, on every bundled model;
* the LAPACK calls of the flow data against numpy / scipy's public functions;
* ``ModeFlow.expm`` (step powers times the Taylor series) against ``scipy.linalg.expm``;
* the scalar step flags of the event search against the whole-array rule;
* orbit metrics (``segment_stats``, candidates pruned by a curvature bound) against
  the dense reference of ``tests/exact_work.py`` and against polishing everything.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import sympy as sp
from exact_work import reference_stats
from test_numpy_speed import _random_mode

import pwsys
from pwsys.analysis import metrics
from pwsys.analysis.metrics import segment_stats
from pwsys.analysis.periodic import steady_state
from pwsys.core import events
from pwsys.core.engine import _holds
from pwsys.core.flow import BLOCK, ModeFlow, balanced_norm, spectral_radius
from pwsys.errors import PwsysError
from pwsys.spec.expressions import numeric

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted(p for d in ("models", "tests/models", "tests/good_models")
                for p in (ROOT / d).glob("*.yaml"))


def _loaded():
    for path in MODELS:
        yield path.name, pwsys.load(path)


def test_numeric_closures_match_sympy() -> None:
    x, y, w = sp.symbols("x y w", real=True)
    order = {x: 0, y: 1, w: 2}
    exprs = [x + y + w + 2, 3 * x * y * w, x * y - 2 * w + 1.5, -x, x + 4 * y,
             (x + y) ** 2 * w / 7, x ** -1 + y * sp.sin(w), sp.sqrt(x * x + 1) * (y - w),
             2 * x * y * w * (x + 1) * (y + 2) + x + y + w + x * y + 5,
             sp.Min(x, y) + sp.Max(w, 1) * x, sp.cos(x * y) - sp.exp(-w * w) * 3]
    rng = np.random.default_rng(11)
    for _ in range(20):
        v = rng.uniform(0.3, 2.0, size=3)
        subs = {x: v[0], y: v[1], w: v[2]}
        for e in exprs:
            want = float(e.evalf(30, subs=subs))
            got = float(numeric(e, order)(v))
            assert abs(got - want) <= 1e-14 * max(1.0, abs(want)), (e, got, want)
    # Vectorised over a trailing axis, the same values.
    V = rng.uniform(0.3, 2.0, size=(3, 5))
    for e in exprs:
        fn = numeric(e, order)
        col = np.array([float(fn(V[:, k])) for k in range(5)])
        assert np.array_equal(np.broadcast_to(fn(V), 5), col), e


def _assert_same_model(a, b) -> None:
    assert a.parameters == b.parameters
    assert np.array_equal(a.initial_state, b.initial_state)
    assert np.array_equal(a.input_rows, b.input_rows)
    assert np.array_equal(a.generator.omegas, b.generator.omegas)
    for ma, mb in zip(a.modes, b.modes, strict=True):
        assert np.array_equal(ma.M, mb.M)
        assert np.array_equal(ma.output_rows, mb.output_rows, equal_nan=True)
        assert all(np.array_equal(g.row, h.row) and g.text == h.text
                   for g, h in zip(ma.guards, mb.guards, strict=True))
        assert [k for k, _ in ma.output_funcs] == [k for k, _ in mb.output_funcs]
        assert len(ma.output_quads) == len(mb.output_quads)
        for (ka, Qa), (kb, Qb) in zip(ma.output_quads, mb.output_quads, strict=True):
            assert ka == kb and np.array_equal(Qa, Qb)
        for ra, rb in zip(ma.transitions, mb.transitions, strict=True):
            assert (ra.name, ra.target, ra.guard, ra.direction) == \
                (rb.name, rb.target, rb.guard, rb.direction)
            assert (ra.reset is None) == (rb.reset is None)
            assert ra.reset is None or np.array_equal(ra.reset, rb.reset)
            assert (ra.condition_rows is None) == (rb.condition_rows is None)
            if ra.condition_rows is not None:
                assert np.array_equal(ra.condition_rows, rb.condition_rows)
                assert np.array_equal(ra.condition_strict, rb.condition_strict)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_instantiate_many_equals_instantiate(path: Path) -> None:
    cm = pwsys.load(path)
    name = cm.parameter_names[0]
    d = cm.defaults[name]
    sets = [{}, {name: d * 1.25}, {name: d * 0.5 + 0.1}]
    spec = cm.spec.parameters[name]
    if spec.positive or spec.min is not None:
        sets.append({name: -abs(d) - 1.0})  # refused: the error of instantiate, in place
    for o, got in zip(sets, cm.instantiate_many(sets), strict=True):
        try:
            want = cm.instantiate(o)
        except PwsysError as exc:
            assert isinstance(got, PwsysError) and str(got) == str(exc)
            continue
        assert not isinstance(got, Exception), got
        _assert_same_model(want, got)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_forms_and_condition_rows_match_the_expressions(path: Path) -> None:
    hm = pwsys.load(path).instantiate()
    rng = np.random.default_rng(5)
    Z = rng.normal(size=(40, hm.N)) * 3.0
    Z[:, hm.n:] = hm.generator.states(rng.uniform(0, 5, size=40))
    for mode in hm.modes:
        if mode.nonlinear:
            continue
        ref = mode.outputs(Z)
        got = mode.outputs_by_forms(Z)
        # Rounding of the expanded form: relative to the size of its terms.
        scale = np.ones_like(ref)
        for k, Q in mode.output_quads:
            scale[:, k] = 1.0 + np.einsum("kn,nm,km->k", np.abs(Z), np.abs(Q), np.abs(Z))
        assert np.all(np.abs(got - ref) <= 1e-13 * scale + 1e-13 * np.abs(ref))
        for rule in mode.transitions:
            if rule.condition is None or rule.condition_rows is None:
                continue
            for z in Z:
                margin = np.abs(rule.condition_rows @ z).min()
                if margin > 1e-9 * (1 + np.abs(z).max()):  # not on the boundary itself
                    assert _holds(rule, z) == bool(rule.condition(z))


def test_lapack_calls_match_the_public_functions() -> None:
    rng = np.random.default_rng(9)
    for _ in range(500):
        n = int(rng.integers(1, 9))
        M = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.6)
        M *= np.exp(rng.uniform(-6, 6, size=(n, 1)))
        assert spectral_radius(M) == float(np.max(np.abs(np.linalg.eigvals(M))))
        want = (0.0 if not np.any(M) else
                float(np.linalg.norm(scipy.linalg.matrix_balance(M, permute=False)[0], np.inf)))
        assert balanced_norm(M) == want


@pytest.mark.parametrize("spread", [1.0, 1e4])
def test_flow_expm_matches_scipy(spread: float) -> None:
    rng = np.random.default_rng(2)
    for _ in range(25):
        mode = _random_mode(rng, int(rng.integers(2, 6)), spread)
        flow = ModeFlow(mode, float(rng.uniform(0.01, 10.0)))
        B, (d, _) = scipy.linalg.matrix_balance(mode.M, permute=False, separate=True)
        h = flow.h
        for tau in (0.3 * h, h, 5 * h, BLOCK * h, 77.3 * h, 4 * BLOCK * h * (1 - 1e-9),
                    600 * h):
            # Balanced coordinates (as in test_series_matches_expm): a normwise comparison.
            ref = scipy.linalg.expm(B * tau)
            got = flow.expm(tau) * d[None, :] / d[:, None]
            assert np.max(np.abs(got - ref)) <= 1e-11 * np.max(np.abs(ref)), tau / h


def _flags_reference(V, n_g, taus, cur):
    """The step rule on whole arrays (the dense form), as (step, [guards])."""
    S = np.sign(V)
    S[0, :n_g] = np.where(cur != 0, cur, S[0, :n_g])
    change = S[:-1] * S[1:] < 0
    zeros = bool((S[1:, :n_g] == 0).any())
    flags = events._flag_steps_dense(V, n_g, taus, S, change, zeros)
    if flags is None:
        return []
    return [(int(j), np.flatnonzero(flags[j]).tolist()) for j in np.flatnonzero(flags.any(1))]


def test_scalar_step_flags_match_the_array_rule() -> None:
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(400):
        n_g = int(rng.integers(1, 4))
        steps = int(rng.integers(1, 33))
        taus = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, steps)])) * 1e-3
        t = taus[:, None]
        ph = rng.uniform(0, 6, size=(1, n_g))
        w = rng.uniform(5, 3000, size=(1, n_g))
        amp = rng.uniform(0.1, 2, size=(1, n_g))
        off = rng.uniform(-1.5, 1.5, size=(1, n_g)) * amp
        g = amp * np.sin(w * t + ph) + off
        g1 = amp * w * np.cos(w * t + ph)
        g2 = -amp * w * w * np.sin(w * t + ph)
        V = np.hstack([g, g1, g2])
        if rng.random() < 0.2:
            V[int(rng.integers(1, steps + 1)), int(rng.integers(0, n_g))] = 0.0  # a touch
        cur = np.sign(V[0, :n_g])
        cur[rng.random(n_g) < 0.2] *= -1.0
        got = list(events._flag_steps(V.copy(), n_g, taus, cur))
        assert got == _flags_reference(V.copy(), n_g, taus, cur)
        checked += bool(got)
    assert checked > 100


def _period_run(hm):
    """The numpy steady state of ``hm`` and one period of it as exact segments."""
    orbit = steady_state(hm, engine="numpy")
    assert orbit.converged
    run = pwsys.simulate(hm, orbit.t0 + orbit.period, t0=orbit.t0, x0=orbit.x0,
                         mode=orbit.mode0, t_out=np.array([orbit.t0 + orbit.period]))
    return orbit, run


def _driveline_with_kink():
    """The driveline with an output that is neither affine nor a quadratic form:
    ``|delta2_dot|``, whose minima are kinks (the bounded-search fallback)."""
    text = (ROOT / "models" / "driveline.yaml").read_text()
    text = text.replace("  Gamma: Gamma\n", "  Gamma: Gamma\n  speed_abs: abs(delta2_dot)\n", 1)
    assert "speed_abs" in text
    return pwsys.loads(text, "driveline_kink.yaml")


@pytest.mark.parametrize(("kink", "f"), [(False, 1.2), (False, 20.0), (False, 2.6),
                                         (False, 7.0), (True, 7.0), (True, 20.0)])
def test_segment_stats_match_the_dense_reference(kink: bool, f: float) -> None:
    """segment_stats (pruned candidates) against the dense reference of exact_work, in
    pure stick and stick-slip, with quadratic outputs and with a kinked one."""
    cm = _driveline_with_kink() if kink else pwsys.load(ROOT / "models" / "driveline.yaml")
    hm = cm.instantiate({"f": f})
    if kink:
        assert any(hm.n + k not in {hm.n + q for q, _ in m.output_quads}
                   for m in hm.modes for k, _ in m.output_funcs)
    orbit, run = _period_run(hm)
    stats = segment_stats(hm, run.segments, orbit.t0, orbit.t0 + orbit.period)
    ref = reference_stats(hm, run.segments, orbit.t0, orbit.t0 + orbit.period)
    for name, (mx, mn, mean, rms) in ref.items():
        st = stats[name]
        scale = max(abs(mx), abs(mn), 1e-300)
        pairs = [(st.max, mx)]
        if name == "speed_abs":
            # At a kink the reference's searches stop short of the minimum (and
            # Gauss-Legendre is exact for neither mean nor rms): one-sided, below.
            assert st.min >= 0.0
        else:
            pairs += [(st.min, mn), (st.mean, mean), (st.rms, rms)]
        for got, want in pairs:
            assert abs(got - want) <= 1e-9 * scale, (name, got, want)
        assert st.max >= mx - 1e-12 * scale and st.min <= mn + 1e-12 * scale


@pytest.mark.parametrize("f", [1.2, 2.6, 5.3, 7.0, 9.6, 12.0, 35.0])
def test_pruned_candidates_lose_nothing(monkeypatch: pytest.MonkeyPatch, f: float) -> None:
    """Polishing only the sub-intervals the curvature bound lets through gives what
    polishing every sub-interval of every signal gives (to rounding)."""
    hm = pwsys.load(ROOT / "models" / "driveline.yaml").instantiate({"f": f})
    orbit, run = _period_run(hm)
    span = (run.segments, orbit.t0, orbit.t0 + orbit.period)
    pruned = segment_stats(hm, *span)
    keep = metrics._candidates

    def every(table, subs, C):
        best, j, _, _ = keep(table, subs, C)
        return (best, *np.nonzero(np.ones((subs.Y.shape[1], 2, subs.Y.shape[2]), bool)))

    monkeypatch.setattr(metrics, "_candidates", every)
    full = segment_stats(hm, *span)
    for name, st in pruned.items():
        size = max(abs(full[name].max), abs(full[name].min), 1e-300)
        assert abs(st.max - full[name].max) <= 1e-14 * size, name
        assert abs(st.min - full[name].min) <= 1e-14 * size, name


def test_single_threaded_blas_nests_and_restores() -> None:
    """Nested limits are free and keep BLAS at one thread until the outermost ends."""
    from threadpoolctl import threadpool_info

    from pwsys.core import threads

    def blas() -> list[int]:
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    before = blas()
    with threads.single_threaded_blas():
        with threads.single_threaded_blas():
            assert set(blas()) <= {1} and threads._depth == 2
        assert set(blas()) <= {1} and threads._depth == 1
    assert blas() == before and threads._depth == 0


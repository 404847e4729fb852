"""``segment_stats_many`` (a whole chunk of orbits in one pass) against per-item
``segment_stats`` and against the dense reference of ``tests/exact_work.py``.

* on every bundled linear model, orbits at a few parameter sets (the frequency
  varied, so the generator's omegas differ, and one other parameter varied, so
  the matrices differ) in one call: each result equals ``segment_stats`` of its
  item to 1e-13 of the signal's size, and the dense reference to the 1e-9 of
  ``test_numpy_fast_paths``;
* the items shuffled, with items of other models (other signal layouts) and
  items whose interval holds no segment in between: each result is still its
  own item's, so results given to the wrong item, statistics reduced over the
  wrong items or one item's frequencies used for another fail;
* the driveline's pure-stick and stick-slip orbits in one batch, also with a
  kinked output (the closure rule, with its bounded searches, per item);
* outputs that are quadratic forms in some modes only (forms placed per mode);
* an empty call gives an empty list.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from exact_work import reference_stats

import pwsys
from pwsys.analysis.metrics import OutputStats, _signal_table, segment_stats, segment_stats_many
from pwsys.analysis.periodic import steady_state

ROOT = Path(__file__).resolve().parents[1]
# The bundled linear models and the frequency parameter each is swept in.
SWEPT = {"models/driveline.yaml": "f", "models/bilinear.yaml": "f",
         "models/clearance.yaml": "omega", "models/ferri_heck.yaml": "omega",
         "models/hartung.yaml": "omega", "tests/models/coulomb_oscillator.yaml": "f",
         "tests/good_models/block.yaml": "w"}
SAME = 1e-13  # batch against per item, relative to 1 + the signal's largest magnitude
REFERENCE = 1e-9  # against the dense reference (as test_numpy_fast_paths)

Item = tuple  # (HybridModel, list of Segment, t0, t1)


def test_every_bundled_linear_model_is_swept() -> None:
    bundled = {str(p.relative_to(ROOT)) for d in ("models", "tests/models", "tests/good_models")
               for p in (ROOT / d).glob("*.yaml")}
    linear = {p for p in bundled
              if not any(m.nonlinear for m in pwsys.load(ROOT / p).instantiate().modes)}
    assert linear == set(SWEPT)


def _parameter_sets(model: str) -> list[dict[str, float]]:
    """The defaults, the frequency lower and higher, and another parameter changed."""
    cm = pwsys.load(ROOT / model)
    name = SWEPT[model]
    other = next(p for p in cm.parameter_names if p != name)
    return [{}, {name: 0.8 * cm.defaults[name]}, {name: 1.25 * cm.defaults[name]},
            {other: 1.2 * cm.defaults[other]}]


def _orbit_item(hm) -> Item:
    """One period of the numpy steady state of ``hm`` as exact segments."""
    orbit = steady_state(hm, engine="numpy")
    assert orbit.converged, orbit.message
    t1 = orbit.t0 + orbit.period
    run = pwsys.simulate(hm, t1, t0=orbit.t0, x0=orbit.x0, mode=orbit.mode0,
                         t_out=np.array([t1]))
    return hm, run.segments, orbit.t0, t1


@cache
def _items(model: str) -> tuple[Item, ...]:
    """Orbits at the model's parameter sets, each point its own model instance as a
    sweep's chunk makes them (``instantiate_many``)."""
    hms = pwsys.load(ROOT / model).instantiate_many(_parameter_sets(model))
    return tuple(_orbit_item(hm) for hm in hms)


@cache
def _reference(model: str, k: int) -> dict:
    return reference_stats(*_items(model)[k])


def _empty(item: Item) -> Item:
    """The item's model and segments over an interval after its last segment."""
    hm, segments, _, t1 = item
    return hm, segments, t1 + 1.0, t1 + 2.0


def _assert_same(got: dict[str, OutputStats], want: dict[str, OutputStats]) -> None:
    assert list(got) == list(want)
    for name, w in want.items():
        g = got[name]
        size = 1 + max(abs(w.max), abs(w.min))
        for stat in ("max", "min", "mean", "rms"):
            x, y = getattr(g, stat), getattr(w, stat)
            if math.isfinite(y) and math.isfinite(size):
                assert abs(x - y) <= SAME * size, (name, stat, x, y)
            else:  # the statistics of an interval without segments: -inf, inf, nan, nan
                assert x == y or (math.isnan(x) and math.isnan(y)), (name, stat, x, y)


def _assert_reference(got: dict[str, OutputStats], ref: dict) -> None:
    for name, (mx, mn, mean, rms) in ref.items():
        st = got[name]
        scale = max(abs(mx), abs(mn), 1e-300)
        for x, y in ((st.max, mx), (st.min, mn), (st.mean, mean), (st.rms, rms)):
            assert abs(x - y) <= REFERENCE * scale, (name, x, y)
        # The reference's extrema are samples and searches: never beyond the exact ones.
        assert st.max >= mx - 1e-12 * scale and st.min <= mn + 1e-12 * scale, name


@pytest.mark.parametrize("model", sorted(SWEPT))
def test_batch_equals_per_item_and_the_reference(model: str) -> None:
    items = list(_items(model))
    omegas = {tuple(hm.generator.omegas) for hm, *_ in items}
    assert len(omegas) == 3  # three frequencies (the fourth item shares the default's)
    got = segment_stats_many(items)
    assert len(got) == len(items)
    for k, (item, stats) in enumerate(zip(items, got, strict=True)):
        _assert_same(stats, segment_stats(*item))
        _assert_reference(stats, _reference(model, k))


def test_shuffled_mixed_batch_keeps_each_item_its_own() -> None:
    """Items of several models (so several signal layouts), some with intervals that hold
    no segment, in a shuffled order: each result is that of its own item."""
    items = [it for model in sorted(SWEPT) for it in _items(model)]
    items += [_empty(items[0]), _empty(items[5])]
    order = np.random.default_rng(3).permutation(len(items))
    shuffled = [items[k] for k in order]
    got = segment_stats_many(shuffled)
    for item, stats in zip(shuffled, got, strict=True):
        _assert_same(stats, segment_stats(*item))
    # The same items in another order: the same result per item.
    again = segment_stats_many(shuffled[::-1])[::-1]
    for a, b in zip(got, again, strict=True):
        _assert_same(a, b)


def _driveline_with(name: str, expression: str):
    """The driveline with one more output."""
    text = (ROOT / "models" / "driveline.yaml").read_text()
    text = text.replace("  Gamma: Gamma\n", f"  Gamma: Gamma\n  {name}: {expression}\n", 1)
    assert name in text
    return pwsys.loads(text, f"driveline_{name}.yaml")


def _driveline_with_kink():
    """The driveline with ``|delta2_dot|``: neither affine nor a quadratic form (kinks)."""
    return _driveline_with("speed_abs", "abs(delta2_dot)")


@pytest.mark.parametrize("kink", [False, True])
def test_driveline_stick_and_stick_slip_in_one_batch(kink: bool) -> None:
    """f = 7 Hz (stick-slip) and 30 Hz (pure stick) and others, one damping changed, and an
    empty interval, in one call; with a kinked output the closure rule runs per item."""
    cm = _driveline_with_kink() if kink else pwsys.load(ROOT / "models" / "driveline.yaml")
    sets = [{"f": 7.0}, {"f": 30.0}, {"f": 2.6}, {"f": 20.0, "C": 2.0}, {"f": 12.0}]
    items = [_orbit_item(hm) for hm in cm.instantiate_many(sets)]
    stick = items[0][0].mode_index("stick")
    modes = [{seg.mode for seg in segs} for _, segs, _, _ in items]
    assert modes[0] != {stick} and modes[1] == {stick}  # stick-slip and pure stick
    items.insert(2, _empty(items[1]))
    got = segment_stats_many(items)
    for item, stats in zip(items, got, strict=True):
        _assert_same(stats, segment_stats(*item))
    assert all(math.isnan(st.mean) and st.max == -math.inf for st in got[2].values())
    if not kink:  # (7 Hz at the defaults is checked against it with the other models)
        _assert_reference(got[1], reference_stats(*items[1]))


def test_forms_that_differ_by_mode() -> None:
    """``Tf delta2`` is a quadratic form while sticking (Tf = Gamma) and affine while
    slipping (Tf = +-Tsf): the modes' sets of forms differ, and each sub-interval's
    forms are placed by its mode."""
    cm = _driveline_with("work", "Tf*delta2")
    items = [_orbit_item(hm) for hm in cm.instantiate_many([{"f": 5.6}, {"f": 30.0},
                                                            {"f": 2.6}])]
    assert len(_signal_table(items[0][0]).form_sets) == 2
    got = segment_stats_many(items)
    for item, stats in zip(items, got, strict=True):
        _assert_same(stats, segment_stats(*item))
    _assert_reference(got[0], reference_stats(*items[0]))


def test_no_items() -> None:
    assert segment_stats_many([]) == []


def test_quadratic_form_at_rounding_noise_needs_no_search(monkeypatch) -> None:
    """The driveline's power loss (a quadratic form) at 1.98 Hz: its interpolant's last
    Legendre coefficients sit just above the resolution threshold (the rounding of
    large terms), which once sent it to the bounded search for kinks. A form has no
    kink: its exact value at the polished instant is taken, and agrees with the dense
    reference."""
    from pwsys.analysis import metrics

    def no_search(*args, **kwargs):
        raise AssertionError("a quadratic form went to the bounded search")

    monkeypatch.setattr(metrics, "_bounded_search", no_search)
    cm = pwsys.load(ROOT / "models" / "driveline.yaml")
    item = _orbit_item(cm.instantiate({"f": float(np.linspace(1, 40, 200)[5])}))
    hm = item[0]
    forms = {hm.output_names[k] for k, _ in hm.modes[0].output_quads}
    assert "power_loss" in forms
    got = segment_stats(*item)
    ref = reference_stats(*item)
    _assert_reference({k: got[k] for k in forms}, {k: ref[k] for k in forms})

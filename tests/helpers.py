"""Paths and models shared by the test modules (loaded once per session)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pwsys

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
TESTS = ROOT / "tests"
# Set by conftest's session start: whether pwsys.warmup() ran and whether it compiled.
SESSION: dict[str, bool] = {"warmed_up": False, "compiled_at_start": False}


@cache
def load_model(name: str) -> pwsys.CompiledModel:
    """``models/<name>.yaml``, or a path relative to the checkout, loaded once."""
    path = MODELS / f"{name}.yaml" if "/" not in name else ROOT / name
    return pwsys.load(path)


def run_cli(capsys, *argv: object) -> tuple[int, str, str]:
    """``pwsys ARGV...`` in this process: exit code, stdout and stderr (argparse's exits
    included)."""
    from pwsys import cli

    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return rc, out, err


def unreported_bifurcations(result) -> list[tuple[str, int, float]]:
    """What a continuation result's points show and its special points do not name:
    ``(type, branch, value)`` for each period doubling (the product of ``1 + mu`` over
    the Floquet multipliers changing sign between consecutive points of one transition
    sequence) and each fold (the parameter turning back at a point between two of the
    same sequence) without a special point of that type on the branch within the
    points' span. Read from the reported points alone, not from how they were found."""
    import numpy as np

    missing = []
    for branch in result.branches:
        pts = branch.points
        named = {t: [s.value for s in result.special_points
                     if s.branch == branch.id and s.type == t]
                 for t in ("period_doubling", "fold")}

        def named_within(kind, lo, hi, named=named):
            return any(lo - 1e-9 <= v <= hi + 1e-9 for v in named[kind])

        def pd_test(p):
            mu = np.array([complex(*m) for m in p.floquet_multipliers])
            return float(np.prod(1.0 + mu).real) if mu.size else None

        for a, b in zip(pts, pts[1:], strict=False):
            fa, fb = pd_test(a), pd_test(b)
            if a.sequence == b.sequence and fa is not None and fb is not None \
                    and fa * fb < 0:
                lo, hi = sorted((a.value, b.value))
                if not named_within("period_doubling", lo, hi):
                    missing.append(("period_doubling", branch.id, 0.5 * (lo + hi)))
        for a, b, c in zip(pts, pts[1:], pts[2:], strict=False):
            if a.sequence == b.sequence == c.sequence \
                    and (b.value - a.value) * (c.value - b.value) < 0:
                lo, hi = min(a.value, b.value, c.value), max(a.value, b.value, c.value)
                span = hi - lo
                if not named_within("fold", lo - span, hi + span):
                    missing.append(("fold", branch.id, b.value))
    return missing

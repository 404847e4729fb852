"""Results as pandas data frames (``to_pandas()`` of every result type).

pandas is optional (``pip install "pwsys[pandas]"``): it is imported only when a
frame is asked for. A frame's ``attrs["units"]`` holds the units the model
declares (and ``attrs["model"]`` its name, for analysis results).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import PwsysError

STATS = ("max", "min", "mean", "rms")


def frame(columns: Mapping[str, Any], *, units: Mapping[str, str], model: str | None = None,
          index: str | None = None) -> Any:
    """A ``pandas.DataFrame`` of ``columns`` (name -> equal-length sequence), with the
    units (and the model's name) in ``attrs`` and, optionally, one column as the
    index."""
    try:
        import pandas as pd
    except ImportError:
        raise PwsysError("to_pandas() needs pandas: pip install 'pwsys[pandas]' (or pandas)"
                         ) from None
    df = pd.DataFrame(dict(columns))
    if index is not None:
        df = df.set_index(index)
    if model is not None:
        df.attrs["model"] = model
    df.attrs["units"] = dict(units)
    return df


def stat_columns(points: list[Any], names: list[str]) -> dict[str, list[float]]:
    """``<name>_<stat>`` columns of the statistics of sweep or branch points (NaN where a
    point has none)."""
    nan = float("nan")
    return {f"{n}_{s}": [p.outputs.get(n, {}).get(s, nan) for p in points]
            for n in names for s in STATS}

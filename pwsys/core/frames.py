"""Results as pandas data frames and xarray datasets (``to_pandas()``, ``to_xarray()``).

pandas and xarray are optional (``pip install "pwsys[pandas]"``, ``"pwsys[xarray]"``):
each is imported only when asked for. A frame's ``attrs["units"]`` holds the units
the model declares (and ``attrs["model"]`` its name, for analysis results); in a
dataset every variable carries its own ``units`` attribute, the dataset the model's
name.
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


def dataset(frame_: Any) -> Any:
    """The ``xarray.Dataset`` of a frame from :func:`frame`: its index as the dimension,
    each column a variable with its unit as ``attrs["units"]``."""
    try:
        import xarray as xr
    except ImportError:
        raise PwsysError("to_xarray() needs xarray: pip install 'pwsys[xarray]' (or xarray)"
                         ) from None
    ds = xr.Dataset.from_dataframe(frame_)
    units = frame_.attrs.get("units", {})
    for name in list(ds.variables):
        signal, _, stat = str(name).rpartition("_")
        unit = units.get(str(name)) or (units.get(signal) if stat in STATS else None)
        if unit:
            ds[name].attrs["units"] = unit
    ds.attrs = {k: v for k, v in frame_.attrs.items() if k != "units"}
    return ds


def html_summary(title: str, header: list[str], rows: list[list[Any]], more: int = 0) -> str:
    """A notebook's view of a result (``_repr_html_``): its one-line summary and a small
    table of its first rows (numbers to 6 significant digits)."""
    from html import escape

    def cell(v: Any) -> str:
        return f"{v:.6g}" if isinstance(v, float) else escape(str(v))

    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>"
                   for row in rows)
    tail = f"<p>... and {more} more</p>" if more else ""
    return (f"<p><code>{escape(title)}</code></p><table><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>{tail}")


def stat_columns(points: list[Any]) -> dict[str, list[float]]:
    """``<name>_<stat>`` columns of the statistics of sweep or branch points, every signal
    any point has (NaN where a point has none)."""
    nan = float("nan")
    names = list(dict.fromkeys(k for p in points for k in p.outputs))
    return {f"{n}_{s}": [p.outputs.get(n, {}).get(s, nan) for p in points]
            for n in names for s in STATS}

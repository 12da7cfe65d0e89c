"""`Result.to_xarray()` and `Result.to_dataframe()`: the run with its units and long names."""

from __future__ import annotations

from typing import Any

from quadrobust.io import units as U


def result_to_xarray(result: Any) -> Any:
    """The Dataset timeseries.nc holds (io/dataset.py), configuration attributes included."""
    from quadrobust.io.dataset import run_dataset

    return run_dataset(result, history="Result.to_xarray()")


def result_to_dataframe(result: Any) -> Any:
    """A DataFrame indexed by time in s (index name `t`), one float64 column per other signal;
    df.attrs holds `units` and `long_names` (column -> text, the index `t` included), and
    controller, scenario, status and t_stop."""
    import pandas as pd

    cols = list(result.columns)
    i = cols.index("t")
    df = pd.DataFrame({c: result.data[:, j] for j, c in enumerate(cols) if j != i},
                      index=pd.Index(result.data[:, i], name="t"))
    df.attrs["units"] = {c: U.unit(c) for c in cols}
    df.attrs["long_names"] = {c: U.long_name(c) for c in cols}
    df.attrs.update(controller=result.controller, scenario=result.scenario,
                    status=result.status, t_stop=float(result.t_stop))
    return df

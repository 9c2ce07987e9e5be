"""Stage ``trace_prep``: record the paper's traces and validate real ones."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from avlib.envs.vista.recorder import prepare_traces
from avlib.envs.vista.trace import Trace

if TYPE_CHECKING:
    import pandas as pd

    from avlib.config import Params


def trace_prep(params: Params, out_dir: str | Path) -> list[Path]:
    """Record the paper's traces into ``out_dir`` and validate real ones in ``data/traces/raw``."""
    return prepare_traces(params, Path(out_dir))


def trace_table(traces: list[Path]) -> pd.DataFrame:
    """One row per trace folder: frames, duration, length and good segments (as ``avlib traces check`` prints)."""
    import pandas as pd

    return pd.DataFrame([{"trace": p.name, **Trace.load(p).summary()} for p in traces])

"""Error metrics of docs/method.md section 7.3: maximum absolute error, RMS error, RMS normalised by peak force."""

from __future__ import annotations

import numpy as np
import pandas as pd


def force_errors(estimate, truth, time, t_from: float = 0.0, t_to: float = np.inf) -> dict[str, float]:
    """Errors of one force over t_from <= time <= t_to: max |e| [N], RMS [N], RMS / max |truth| [-]."""
    window = (np.asarray(time) >= t_from) & (np.asarray(time) <= t_to)
    e = np.asarray(estimate)[window] - np.asarray(truth)[window]
    peak = float(np.max(np.abs(np.asarray(truth)[window])))
    rms = float(np.sqrt(np.mean(e * e)))
    return {"max_abs_error_N": float(np.max(np.abs(e))), "rms_error_N": rms,
            "rms_normalised": rms / peak if peak > 0 else float("nan")}


def error_table(estimates: dict, truth: pd.DataFrame, forces, t_from: float = 0.0,
                t_to: float = np.inf) -> pd.DataFrame:
    """One row per force; `estimates[name]` and `truth[name + '_true']` on `truth['time']`."""
    rows = {name: force_errors(estimates[name], truth[f"{name}_true"], truth["time"], t_from, t_to)
            for name in forces}
    return pd.DataFrame.from_dict(rows, orient="index")

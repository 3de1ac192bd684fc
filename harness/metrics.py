"""Error metrics of docs/method.md section 7.3.

Per force, over a time window: the maximum absolute error [N], the RMS error [N], and three
normalisations of the RMS error:

- `rms_normalised`: by the force's peak magnitude over the window (section 7.3, the paper's
  habit); unfair to a force that stays near zero (a lateral force on a straight road);
- `rms_over_axle_load`: by the static load of the force's axle (front for `*_f`, `*_fl`,
  `*_fr`, rear otherwise), a scale every manoeuvre shares;
- `rms_over_floor_peak`: by the larger of the peak and `PEAK_FLOOR_SHARE` (10 %) of that static
  axle load; the report's floors are held to this one, so that a near-zero force is judged
  against a force the truck could really carry.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

PEAK_FLOOR_SHARE = 0.10
"""Smallest peak a force is normalised by, as a share of its axle's static load [-]."""


def axle_of(force: str) -> int:
    """0 for a front-axle force (`F_x_f`, `F_z_fl`, ...), 1 for a rear one."""
    return 0 if force.split("_")[-1].startswith("f") else 1


def force_errors(estimate, truth, time, t_from: float = 0.0, t_to: float = np.inf,
                 static_axle_load: float = float("nan")) -> dict[str, float]:
    """Errors of one force over t_from <= time <= t_to [s]; `static_axle_load` [N] of its axle."""
    window = (np.asarray(time) >= t_from) & (np.asarray(time) <= t_to)
    e = np.asarray(estimate)[window] - np.asarray(truth)[window]
    peak = float(np.max(np.abs(np.asarray(truth)[window])))
    rms = float(np.sqrt(np.mean(e * e)))
    floor_peak = max(peak, PEAK_FLOOR_SHARE * static_axle_load) if static_axle_load > 0 else peak
    return {"max_abs_error_N": float(np.max(np.abs(e))), "rms_error_N": rms,
            "rms_normalised": rms / peak if peak > 0 else float("nan"),
            "rms_over_axle_load": rms / static_axle_load if static_axle_load > 0 else float("nan"),
            "rms_over_floor_peak": rms / floor_peak if floor_peak > 0 else float("nan")}


def error_table(estimates: dict, truth: pd.DataFrame, forces, t_from: float = 0.0, t_to: float = np.inf,
                static_axle_loads: tuple[float, float] = (float("nan"), float("nan"))) -> pd.DataFrame:
    """One row per force; `estimates[name]` and `truth[name + '_true']` on `truth['time']`.

    `static_axle_loads`: front and rear static axle loads [N] of the truck (the plant's), for
    the normalisations by axle load; without them those columns are NaN.
    """
    rows = {name: force_errors(estimates[name], truth[f"{name}_true"], truth["time"], t_from, t_to,
                               static_axle_loads[axle_of(name)])
            for name in forces}
    return pd.DataFrame.from_dict(rows, orient="index")

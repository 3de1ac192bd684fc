"""Plots in the style of the paper's figures: estimate against true, a zoom, the error.

The estimate is drawn as a solid line and the true force as a thin black dashed line over it,
so both stay visible where they coincide and where the estimate chatters; every axis carries
its unit.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

IN_PLANE = ("F_x_f", "F_x_r", "F_y_f", "F_y_r")
VERTICAL = ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")
TRUE_STYLE = dict(lw=0.9, color="black", ls="--", zorder=3)
ESTIMATE_STYLE = dict(lw=1.6, color="tab:blue", alpha=0.85, zorder=2)
ERROR_STYLE = dict(lw=0.7, color="tab:red")
TITLES = {"F_x_f": "Front longitudinal force", "F_x_r": "Rear longitudinal force",
          "F_y_f": "Front lateral force", "F_y_r": "Rear lateral force",
          "F_z_fl": "Front left vertical force", "F_z_fr": "Front right vertical force",
          "F_z_rl": "Rear left vertical force", "F_z_rr": "Rear right vertical force"}


def plot_forces(truth: pd.DataFrame, estimate: pd.DataFrame, title: str, path: Path,
                zoom: tuple[float, float] = (7.0, 8.0), error_from: float = 1.0, true_label: str = "true") -> Path:
    """Three rows per force group (paper figures 6-8 and 12-13): whole run, zoom, error.

    `truth` has `time` and `<force>_true` [N]; `estimate` has `time` and `<force>` [N].
    Writes one PNG with the in-plane forces and the vertical forces side by side.
    """
    t = truth["time"].to_numpy()
    forces = IN_PLANE + VERTICAL
    fig, axes = plt.subplots(3, len(forces), figsize=(3.2 * len(forces), 8.0), squeeze=False)
    in_zoom = (t >= zoom[0]) & (t <= zoom[1])
    settled = t >= error_from
    for column, name in enumerate(forces):
        true, est = truth[f"{name}_true"].to_numpy(), estimate[name].to_numpy()
        top, middle, bottom = axes[0, column], axes[1, column], axes[2, column]
        top.plot(t, true, label=true_label, **TRUE_STYLE)
        top.plot(t, est, label="estimate", **ESTIMATE_STYLE)
        top.set_title(TITLES[name], fontsize=9)
        middle.plot(t[in_zoom], true[in_zoom], **TRUE_STYLE)
        middle.plot(t[in_zoom], est[in_zoom], **ESTIMATE_STYLE)
        middle.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s", fontsize=8)
        bottom.plot(t[settled], est[settled] - true[settled], **ERROR_STYLE)
        bottom.set_title("error, estimate - true", fontsize=8)
        bottom.set_xlabel("time [s]", fontsize=8)
        for ax, label in ((top, "force [N]"), (middle, "force [N]"), (bottom, "error [N]")):
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.set_ylabel(label, fontsize=7)
        if column == 0:
            top.legend(fontsize=7)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_comparison(truth: pd.DataFrame, estimates: dict[str, pd.DataFrame], forces, path: Path,
                    zoom: tuple[float, float] = (7.0, 8.0), title: str = "", true_label: str = "true") -> Path:
    """One column per estimate (label -> frame); per force, zoomed, estimate against true and,
    below it, the error on its own scale."""
    t = truth["time"].to_numpy()
    window = (t >= zoom[0]) & (t <= zoom[1])
    fig, axes = plt.subplots(2 * len(forces), len(estimates), figsize=(4.4 * len(estimates), 2.0 * len(forces) + 1.0),
                             squeeze=False, sharex=True, gridspec_kw=dict(height_ratios=[2, 1] * len(forces)))
    for column, (label, estimate) in enumerate(estimates.items()):
        for row, name in enumerate(forces):
            true, est = truth[f"{name}_true"].to_numpy()[window], estimate[name].to_numpy()[window]
            ax, error = axes[2 * row, column], axes[2 * row + 1, column]
            ax.plot(t[window], true / 1e3, label=true_label, **TRUE_STYLE)
            ax.plot(t[window], est / 1e3, label="estimate", **ESTIMATE_STYLE)
            ax.set_title(f"{TITLES[name]}: {label}", fontsize=8)
            ax.set_ylabel(f"{name} [kN]", fontsize=7)
            error.plot(t[window], est - true, **ERROR_STYLE)
            error.set_ylabel("error [N]", fontsize=7)
            for a in (ax, error):
                a.tick_params(labelsize=7)
                a.grid(alpha=0.3)
        axes[-1, column].set_xlabel("time [s]", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path

"""Plots in the style of the paper's figures: estimate against true, a zoom, the error."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

IN_PLANE = ("F_x_f", "F_x_r", "F_y_f", "F_y_r")
VERTICAL = ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")
TITLES = {"F_x_f": "Front longitudinal force", "F_x_r": "Rear longitudinal force",
          "F_y_f": "Front lateral force", "F_y_r": "Rear lateral force",
          "F_z_fl": "Front left vertical force", "F_z_fr": "Front right vertical force",
          "F_z_rl": "Rear left vertical force", "F_z_rr": "Rear right vertical force"}


def plot_forces(truth: pd.DataFrame, estimate: pd.DataFrame, title: str, path: Path,
                zoom: tuple[float, float] = (7.0, 8.0), error_from: float = 1.0) -> Path:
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
        top.plot(t, est, lw=0.6, label="estimation")
        top.plot(t, true, lw=1.4, label="model")
        top.set_title(TITLES[name], fontsize=9)
        middle.plot(t[in_zoom], est[in_zoom], lw=0.6)
        middle.plot(t[in_zoom], true[in_zoom], lw=1.4)
        middle.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s", fontsize=8)
        bottom.plot(t[settled], est[settled] - true[settled], lw=0.6, color="tab:red")
        bottom.set_title("error", fontsize=8)
        bottom.set_xlabel("time (s)")
        for ax in (top, middle, bottom):
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        if column == 0:
            for ax in (top, middle, bottom):
                ax.set_ylabel("N")
            top.legend(fontsize=7)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_comparison(truth: pd.DataFrame, estimates: dict[str, pd.DataFrame], forces, path: Path,
                    zoom: tuple[float, float] = (7.0, 8.0), title: str = "") -> Path:
    """One column per estimate (label -> frame), one row per force, zoomed: estimate vs true."""
    t = truth["time"].to_numpy()
    window = (t >= zoom[0]) & (t <= zoom[1])
    fig, axes = plt.subplots(len(forces), len(estimates), figsize=(4.2 * len(estimates), 2.4 * len(forces)),
                             squeeze=False, sharex=True)
    for column, (label, estimate) in enumerate(estimates.items()):
        for row, name in enumerate(forces):
            ax = axes[row, column]
            ax.plot(t[window], estimate[name].to_numpy()[window], lw=0.6, label="estimation")
            ax.plot(t[window], truth[f"{name}_true"].to_numpy()[window], lw=1.4, label="model")
            ax.set_title(f"{TITLES[name]}: {label}", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            if column == 0:
                ax.set_ylabel("N")
        axes[-1, column].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path

"""Plots of estimated against true contact forces, in the style of the paper's figures.

`plot_forces` writes one figure per force group (`FORCE_GROUPS`: longitudinal, lateral,
vertical), a column per force and three rows: the whole run, a zoom, and the error after the
settling time. Forces are drawn in kN; the errors of a figure in N while they all stay below
1 kN, in kN beyond, so that every tick has a few digits. The error row is the estimate's alone
(a peer's error, often larger, would flatten it; the rows above show the peer).

The colours of every force figure of the harness are `COLOURS`: the estimate under test, the
reference (the true force, a thin dashed line over the others, so that it stays visible where
they coincide and where an estimate chatters) and a peer (another estimate beside it, such as
the Kalman-filter baseline). An error is drawn in the colour of its estimate.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

FORCE_GROUPS = {"longitudinal": ("F_x_f", "F_x_r"), "lateral": ("F_y_f", "F_y_r"),
                "vertical": ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")}
COLOURS = {"estimate": "tab:blue", "reference": "black", "peer": "tab:orange"}
REFERENCE_STYLE = dict(lw=0.9, color=COLOURS["reference"], ls="--", zorder=3)
ESTIMATE_STYLE = dict(lw=1.6, color=COLOURS["estimate"], alpha=0.85, zorder=2)
PEER_STYLE = dict(lw=1.1, color=COLOURS["peer"], alpha=0.9, zorder=1)
ERROR_LINE = dict(lw=0.7)  # an error: thinner than its estimate, in its colour
TITLES = {"F_x_f": "Front longitudinal force", "F_x_r": "Rear longitudinal force",
          "F_y_f": "Front lateral force", "F_y_r": "Rear lateral force",
          "F_z_fl": "Front left vertical force", "F_z_fr": "Front right vertical force",
          "F_z_rl": "Rear left vertical force", "F_z_rr": "Rear right vertical force"}
KILO = 1e3        # N per kN
DPI = 100
TITLE_WIDTH = 13  # characters of a wrapped title per inch of figure width
TITLE_LINE = 0.18  # in, height of a line of the title
PANEL_GAP = (0.6, 0.6)  # in, between panels side by side and one above the other: tick labels and a title
SHARED_X_GAP = (0.6, 0.35)  # in, as PANEL_GAP where the panels above the bottom row have no tick labels


def group_paths(path: Path) -> dict[str, Path]:
    """The files `plot_forces` writes for `path`: `<stem>_<group>.png` beside it, by group."""
    return {group: path.with_name(f"{path.stem}_{group}.png") for group in FORCE_GROUPS}


def error_unit(errors) -> tuple[float, str]:
    """(N per unit, unit) of the errors of one figure [N]: N while all stay below 1 kN, kN beyond."""
    largest = max((np.abs(_finite(e)).max(initial=0.0) for e in errors), default=0.0)
    return (1.0, "N") if largest < KILO else (KILO, "kN")


def _finite(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def plot_forces(truth: pd.DataFrame, estimate: pd.DataFrame, title: str, path: Path,
                zoom: tuple[float, float] = (7.0, 8.0), error_from: float = 1.0, true_label: str = "true",
                peer: tuple[str, pd.DataFrame] | None = None, paths: dict[str, Path] | None = None) -> list[Path]:
    """One figure per force group (paper figures 6-8 and 12-13): whole run, zoom, error.

    `truth` has `time` and `<force>_true` [N]; `estimate` (and the frame of `peer`, (label,
    frame), drawn beside it) has `time` and `<force>` [N] on the same time steps. Writes the
    files of `group_paths(path)`, or `paths` (by group) where given, and returns them.
    """
    t = truth["time"].to_numpy()
    in_zoom, settled = (t >= zoom[0]) & (t <= zoom[1]), t >= error_from
    drawn = [("estimate", estimate, ESTIMATE_STYLE)] + ([(peer[0], peer[1], PEER_STYLE)] if peer else [])
    written = []
    for group, group_path in (paths or group_paths(path)).items():
        forces = FORCE_GROUPS[group]
        errors = {name: estimate[name].to_numpy()[settled] - truth[f"{name}_true"].to_numpy()[settled]
                  for name in forces}
        scale, unit = error_unit(errors.values())
        fig, axes = plt.subplots(3, len(forces), figsize=(1.0 + 3.8 * len(forces), 7.6), squeeze=False)
        for column, name in enumerate(forces):
            true = truth[f"{name}_true"].to_numpy()
            top, middle, bottom = axes[:, column]
            for ax, window in ((top, slice(None)), (middle, in_zoom)):
                ax.plot(t[window], true[window] / KILO, label=true_label, **REFERENCE_STYLE)
                for label, frame, style in drawn:
                    ax.plot(t[window], frame[name].to_numpy()[window] / KILO, label=label, **style)
            bottom.plot(t[settled], errors[name] / scale, **{**ESTIMATE_STYLE, **ERROR_LINE})
            top.set_title(TITLES[name], fontsize=10)
            middle.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s", fontsize=9)
            bottom.set_title("error, estimate - true", fontsize=9)
            bottom.set_xlabel("time [s]", fontsize=9)
        for ax, label in zip(axes[:, 0], ("force [kN]", "force [kN]", f"error [{unit}]")):
            ax.set_ylabel(label, fontsize=9)
        _finish(fig, axes, title, group_path)
        written.append(group_path)
    return written


def plot_comparison(truth: pd.DataFrame, estimates: dict[str, pd.DataFrame], forces, path: Path,
                    zoom: tuple[float, float] = (7.0, 8.0), title: str = "", true_label: str = "true") -> Path:
    """One column per estimate (label -> frame); per force, zoomed, estimate against true and,
    below it, the error on its own scale (its unit chosen per column, as `error_unit` does per figure)."""
    t = truth["time"].to_numpy()
    window = (t >= zoom[0]) & (t <= zoom[1])
    errors = {(label, name): estimate[name].to_numpy()[window] - truth[f"{name}_true"].to_numpy()[window]
              for label, estimate in estimates.items() for name in forces}
    fig, axes = plt.subplots(2 * len(forces), len(estimates), figsize=(4.4 * len(estimates), 2.0 * len(forces) + 1.4),
                             squeeze=False, sharex=True, gridspec_kw=dict(height_ratios=[2, 1] * len(forces)))
    for column, (label, estimate) in enumerate(estimates.items()):
        scale, unit = error_unit(errors[label, name] for name in forces)  # a column's errors, as a figure's
        for row, name in enumerate(forces):
            ax, error = axes[2 * row, column], axes[2 * row + 1, column]
            ax.plot(t[window], truth[f"{name}_true"].to_numpy()[window] / KILO, label=true_label, **REFERENCE_STYLE)
            ax.plot(t[window], estimate[name].to_numpy()[window] / KILO, label="estimate", **ESTIMATE_STYLE)
            ax.set_title(f"{TITLES[name]}: {label}", fontsize=9)
            ax.set_ylabel(f"{name} [kN]", fontsize=8)
            error.plot(t[window], errors[label, name] / scale, **{**ESTIMATE_STYLE, **ERROR_LINE})
            error.set_ylabel(f"error [{unit}]", fontsize=8)
        axes[-1, column].set_xlabel("time [s]", fontsize=9)
    _finish(fig, axes, title, path, SHARED_X_GAP)
    return path


def _finish(fig, axes, title: str, path: Path, gap: tuple[float, float] = PANEL_GAP) -> None:
    """Grid and ticks on every axis, the title wrapped to the figure's width, the legend under the
    panels, fixed margins (a layout engine would take as long as the drawing); writes `path`."""
    for ax in axes.flat:
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    width, height = fig.get_size_inches()
    wrapped = "\n".join(textwrap.fill(line, int(TITLE_WIDTH * width)) for line in title.splitlines())
    fig.suptitle(wrapped, fontsize=10, y=1 - 0.1 / height, va="top")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9, frameon=False)
    rows, columns = axes.shape
    top, bottom, left, right = 0.5 + TITLE_LINE * len(wrapped.splitlines()), 0.95, 0.8, 0.2  # inches
    panel_width = (width - left - right - (columns - 1) * gap[0]) / columns
    panel_height = (height - top - bottom - (rows - 1) * gap[1]) / rows
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=gap[0] / panel_width, hspace=gap[1] / panel_height)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)

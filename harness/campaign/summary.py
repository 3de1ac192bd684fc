"""`summary.md` and plots of a campaign's table: the sensitivities, worst cases first.

Per run, the worst in-plane error (largest RMS error over peak force [%] of F_x_f, F_x_r,
F_y_f, F_y_r) and the worst vertical error (of the four F_z). The sensitivity of a variant on a
truck: the worst errors (averaged over the seeds and any other axis, in the scenario where they
are largest), and the largest increase of one force's error over the nominal variant (the one
without deliberate errors), in percentage points, with that force and scenario: the worst
error can stay where it was while another force's error grows. Plots: the worst errors of
every run against each axis that takes more than one value (`error_vs_<axis>.png`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .spec import Campaign

IN_PLANE, VERTICAL = ("F_x_f", "F_x_r", "F_y_f", "F_y_r"), ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")
MEASURE = "rms_over_floor_peak"  # as the report's floors: RMS over the peak, at least 10 % of the axle load
PLOTTED_AXES = ("scenario", "vehicle", "observer", "sensors", "sensor_seed", "road_seed", "step_s", "variant")


def worst_errors(table: pd.DataFrame) -> pd.DataFrame:
    """The finished runs with `in_plane_percent`, `vertical_percent` and the force of each."""
    ok = table[table["status"] == "ok"].copy() if "status" in table else table.iloc[:0].copy()
    for name, forces in (("in_plane", IN_PLANE), ("vertical", VERTICAL)):
        if ok.empty:
            ok[f"{name}_percent"], ok[f"{name}_force"] = pd.Series(dtype=float), pd.Series(dtype=str)
            continue
        values = ok[[f"{force}.{MEASURE}" for force in forces]].astype(float) * 100.0
        ok[f"{name}_percent"] = values.max(axis=1)
        ok[f"{name}_force"] = [forces[k] for k in np.nanargmax(values.to_numpy(), axis=1)] if len(ok) else []
    return ok


def nominal_variants(campaign: Campaign) -> list[str]:
    return [v.name for v in campaign.variants.values()
            if not (v.estimator or v.sensor_scale or v.sensor_bias or v.plant)]


def sensitivity_table(table: pd.DataFrame, campaign: Campaign) -> pd.DataFrame:
    """One row per variant and truck: worst errors [%] and the largest increase of a force's error [pp].

    Each force's RMS error over peak [%] is averaged over the seeds (and every axis but the
    variant, truck and scenario); the increase is that of the variant over the nominal variant,
    force by force and scenario by scenario, and the largest is given with its force and scenario.
    """
    runs = worst_errors(table)
    if runs.empty:
        return pd.DataFrame()
    columns = {force: f"{force}.{MEASURE}" for force in IN_PLANE + VERTICAL}
    keys = ["variant", "vehicle", "scenario"]
    per_force = (runs.set_index(keys)[list(columns.values())].astype(float) * 100.0).rename(
        columns={c: f for f, c in columns.items()}).groupby(level=keys, sort=False).mean()
    worst = runs.groupby(keys)[["in_plane_percent", "vertical_percent"]].mean()  # sorted: looked up by key
    nominal = nominal_variants(campaign)
    reference = per_force.xs(nominal[0], level="variant") if nominal and nominal[0] in set(runs["variant"]) else None
    rows = []
    for (variant, vehicle), group in per_force.groupby(level=["variant", "vehicle"], sort=False):
        row = {"variant": variant, "vehicle": vehicle}
        for name, label, forces in (("in_plane", "in-plane", IN_PLANE), ("vertical", "vertical", VERTICAL)):
            by_scenario = worst.loc[(variant, vehicle), f"{name}_percent"]
            row[f"worst {label} [%]"] = by_scenario.max()
            if reference is not None:
                mine = group.droplevel(["variant", "vehicle"])[list(forces)]
                increase = (mine - reference.xs(vehicle, level="vehicle").reindex(mine.index)[list(forces)]).stack()
                scenario, force = increase.idxmax()
                row[f"{label} increase [pp]"] = increase.max()
                row[f"{label}: force, scenario"] = f"{force}, {scenario}" if increase.max() >= 0.005 else "-"
        row["runs"] = int(((runs["variant"] == variant) & (runs["vehicle"] == vehicle)).sum())
        rows.append(row)
    result = pd.DataFrame(rows)
    if reference is not None:
        order = result[["in-plane increase [pp]", "vertical increase [pp]"]].max(axis=1)
    else:
        order = result[["worst in-plane [%]", "worst vertical [%]"]].max(axis=1)
    return result.iloc[(-order).argsort(kind="stable")].reset_index(drop=True)


def markdown(frame: pd.DataFrame) -> str:
    """A Markdown table; errors [%] with two decimals, changes [pp] with their sign."""
    def cell(column: str, value) -> str:
        if isinstance(value, float):
            return f"{round(value, 2) + 0.0:+.2f}" if "[pp]" in column else f"{value:.2f}"
        return str(value)
    lines = ["| " + " | ".join(frame.columns) + " |", "| " + " | ".join(["---"] * len(frame.columns)) + " |"]
    lines += ["| " + " | ".join(cell(c, v) for c, v in zip(frame.columns, row)) + " |"
              for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def plot_axes(table: pd.DataFrame, folder: Path) -> list[Path]:
    """error_vs_<axis>.png for each axis with more than one value: worst in-plane and vertical error per run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    runs = worst_errors(table)
    written = []
    for axis in PLOTTED_AXES:
        values = list(dict.fromkeys(runs[axis])) if axis in runs else []
        if len(values) < 2:
            continue
        figure, panels = plt.subplots(1, 2, figsize=(max(8.0, 0.6 * len(values) + 4.0), 4.5))
        position = runs[axis].map({v: k for k, v in enumerate(values)}).to_numpy(dtype=float)
        jitter = np.random.default_rng(0).uniform(-0.15, 0.15, len(runs))
        for panel, name in zip(panels, ("in_plane", "vertical")):
            for vehicle, marker in zip(sorted(runs["vehicle"].unique()), "os^v"):
                chosen = (runs["vehicle"] == vehicle).to_numpy()
                panel.scatter(position[chosen] + jitter[chosen], runs[f"{name}_percent"][chosen], marker=marker,
                              alpha=0.6, label=vehicle)
            panel.set_xticks(range(len(values)), [str(v) for v in values], rotation=60 if len(values) > 4 else 0,
                             ha="right" if len(values) > 4 else "center", fontsize=8)
            panel.set_ylabel(f"worst {name.replace('_', '-')} RMS error / peak [%]")
            panel.set_xlabel(f"{axis} [s]" if axis == "step_s" else axis)
            panel.grid(alpha=0.3)
            panel.legend(fontsize=8)
        figure.tight_layout()
        path = folder / f"error_vs_{axis}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        written.append(path)
    return written


def write_summary(table: pd.DataFrame, campaign: Campaign, folder: Path,
                  wall_time_s: float) -> tuple[Path, pd.DataFrame]:
    """summary.md and the plots in `folder`; returns the file and the sensitivity table."""
    sensitivities = sensitivity_table(table, campaign)
    failed = table[table["status"] != "ok"]
    nominal = nominal_variants(campaign)
    lines = [f"# Campaign {campaign.path.stem}", "", campaign.description, "",
             f"{len(table)} of {len(campaign.runs)} runs finished ({len(failed)} failed); this invocation "
             f"{wall_time_s:.0f} s. FMUs: {campaign.plant.path.name} {campaign.plant.guid}, "
             f"{campaign.estimator.path.name} {campaign.estimator.guid}.", "", "## Sensitivities", "",
             "RMS error over the peak of the true force, the peak taken as at least 10 % of the axle's static "
             "load [%], after each scenario's settling time, mean over the seeds; worst: of the in-plane forces (F_x, F_y) or of the vertical forces (F_z), in the scenario where "
             "it is largest" + (f"; increase: the largest increase of one force's error over the variant "
                                f"`{nominal[0]}` in the same scenario [percentage points], with that force and "
                                "scenario" if nominal else "") + ". Worst cases first.", ""]
    lines += [markdown(sensitivities) if not sensitivities.empty else "No run finished.", ""]
    if not failed.empty:
        lines += ["## Failed runs", "", "| key | scenario | vehicle | variant | attempts | message |",
                  "| --- | --- | --- | --- | --- | --- |"]
        lines += [f"| {r.key} | {r.scenario} | {r.vehicle} | {r.variant} | {r.attempts} | "
                  f"{str(r.message).replace('|', '/')[:300]} |" for r in failed.head(50).itertuples()]
        lines.append("")
    plots = plot_axes(table, folder) if not table.empty else []
    if plots:
        lines += ["## Error against each axis", ""] + [f"![{p.stem}]({p.name})" for p in plots] + [""]
    path = folder / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path, sensitivities

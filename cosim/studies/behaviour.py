"""Two sections of a batch report about how the planners behave, beside the paper's words:

- the real-time prediction error (the paper's Fig. 9): per run, the time average of the
  NNMPC's adaptive-margin errors along and across the vehicles' headings (``pred_error_lng_m``,
  ``pred_error_lat_m``), summarised per scenario and configuration, with ``prediction_error.png``
  (their distribution over the runs; the paper's mean, 1.703 m, for reference);
- the gap the ego merges into (``merge_gap``: 0 the gap beside it at the start, k > 0 k
  vehicles let past), per scenario and configuration, over the successful runs.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from nnmpc.safe_write import save_figure_as  # noqa: E402

PAPER_PRED_ERROR = 1.703  # [m] the paper's mean real-time prediction error (Fig. 9)
PRED_COLUMNS = ("pred_error_lng_m", "pred_error_lat_m")
# The report's namings, passed in (``cosim.studies.report`` imports this module): a row's
# configuration label, and a markdown table of (header, rows).
Label = Callable[[dict, list[str]], str]
Table = Callable[[list[str], list[list[str]]], str]


def _groups(
    df: pd.DataFrame, extra: list[str], label: Label
) -> list[tuple[str, str, pd.DataFrame]]:
    """(scenario, configuration label, its runs) in the table's order; ``label(row, extra)``
    names a configuration as the report's other tables do."""
    keys = df.apply(lambda r: label(r.to_dict(), extra), axis=1)
    out = []
    for sc in dict.fromkeys(df["scenario"]):
        for lab in dict.fromkeys(keys[df["scenario"] == sc]):
            out.append((sc, lab, df[(df["scenario"] == sc) & (keys == lab)]))
    return out


def prediction_error_section(
    df: pd.DataFrame, extra: list[str], folder: Path, label: Label, markdown_table: Table
) -> list[str]:
    """The report's lines on the real-time prediction error, and ``prediction_error.png``;
    none when no run has the columns' values."""
    if not all(c in df for c in PRED_COLUMNS) or df[PRED_COLUMNS[0]].notna().sum() == 0:
        return []
    rows, boxes = [], []
    for sc, lab, g in _groups(df[df[PRED_COLUMNS[0]].notna()], extra, label):
        lng, lat = g[PRED_COLUMNS[0]].to_numpy(float), g[PRED_COLUMNS[1]].to_numpy(float)
        means = (lng.mean(), lat.mean(), np.hypot(lng, lat).mean(), np.percentile(lng, 95))
        rows.append([sc, lab, str(len(g)), *(f"{m:.3f}" for m in means)])
        boxes.append((f"{sc}: {lab.removeprefix('nnmpc ')}", lng, lat))
    _prediction_figure(boxes, folder / "prediction_error.png")
    header = ["scenario", "configuration", "runs", "along [m]", "across [m]",
              "magnitude [m]", "along, 95th pct [m]"]  # fmt: skip
    return [
        "## Real-time prediction error (the paper's Fig. 9)",
        "",
        "Per run, the time average over its planning steps of the adaptive margin's errors: at "
        "each step the largest over the vehicles of the mean one-step-ahead error over the "
        "last 8 steps, along and across each vehicle's heading; means over the runs "
        "(magnitude: of each run's sqrt(along^2 + across^2)). The paper's mean is "
        f"{PAPER_PRED_ERROR} m, in CARLA, against its SGAN's training ADE of 1.872 m.",
        "",
        markdown_table(header, rows),
        "",
        "![real-time prediction error](prediction_error.png)",
        "",
    ]


def _prediction_figure(boxes: list[tuple[str, np.ndarray, np.ndarray]], path: Path) -> None:
    """Box plots of the runs' time-averaged errors along and across, per group."""
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(boxes) + 1.5), 3.8))
    pos = np.arange(len(boxes), dtype=float)
    for offset, part, colour in ((-0.18, 1, "tab:blue"), (0.18, 2, "tab:orange")):
        ax.boxplot([b[part] for b in boxes], positions=pos + offset, widths=0.3,
                   patch_artist=True, boxprops={"facecolor": colour, "alpha": 0.6},
                   medianprops={"color": "k"}, showfliers=False)  # fmt: skip
    ax.axhline(PAPER_PRED_ERROR, color="crimson", ls="--", lw=1)
    ax.plot([], [], "s", color="tab:blue", alpha=0.6, label="along the heading")
    ax.plot([], [], "s", color="tab:orange", alpha=0.6, label="across the heading")
    ax.plot([], [], "--", color="crimson", label=f"paper's mean ({PAPER_PRED_ERROR} m, CARLA)")
    ax.set_xticks(pos, [b[0] for b in boxes], fontsize=6, rotation=35, ha="right")
    # log: the runs' tenths of a metre and the paper's 1.7 m on one axis
    ax.set_yscale("log")
    ax.set_ylabel("time-averaged prediction error [m]")
    save_figure(fig, ax, path)


def save_figure(fig: plt.Figure, ax: plt.Axes, path: Path) -> None:
    """A report's figure written to ``path``: its legend beside the axes (inside, it hid bars
    and markers), a light grid along y, and closed."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    save_figure_as(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def merge_gap_section(
    df: pd.DataFrame, extra: list[str], label: Label, markdown_table: Table
) -> list[str]:
    """The report's lines on the gap merged into; none without ``merge_gap`` values."""
    if "merge_gap" not in df or df["merge_gap"].notna().sum() == 0:
        return []
    rows = []
    ok = df[(df["outcome"] == "success") & df["merge_gap"].notna()]
    for sc, lab, g in _groups(ok, extra, label):
        gap = g["merge_gap"].to_numpy(float)
        rows.append([sc, lab, str(len(g)), f"{gap.mean():.1f}", f"{np.median(gap):g}",
                     f"{100 * np.mean(gap <= 0):.0f}", f"{gap.max():g}",
                     f"{g['completion_time_s'].mean():.1f}"])  # fmt: skip
    header = ["scenario", "configuration", "merges", "gap (mean)", "gap (median)",
              "gap <= 0 %", "gap (max)", "completion [s] (mean)"]  # fmt: skip
    return [
        "## The gap the ego enters",
        "",
        "Counted from where the ego started: of the vehicles in the target lane at the start, "
        "those ahead of it when it merges less those ahead of it at the start (0: the gap "
        "beside it; k: k vehicles let past; below 0: a gap ahead). The paper explains its "
        "times by this: merging into a gap farther ahead takes less time to the goal, and its "
        "NNMPC 'chooses one of the closer gaps' in cooperative and sparse traffic and 'one of "
        "the further gaps' in aggressive and dense traffic. Successful runs only.",
        "",
        markdown_table(header, rows),
        "",
    ]

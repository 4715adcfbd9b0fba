"""``cosim report DIR``: the paper's Table I and Table III from a batch folder, with figures.

Reads ``results.parquet`` (and ``paths.parquet`` for sample paths) and writes ``report.md``,
``success.png``, ``time.png`` and ``paths.png`` into the same folder.  The markdown tables are
padded so that they read in a terminal as well as on a repository page.

Statistics, per group of runs (planner x scenario x every parameter the batch varied):

- success / collision / timeout / error %: share of runs; success with its 95 % Wilson interval
  ``(p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``, z = 1.96;
- completion and merge time [s]: mean over the successful runs, +- t(0.975, n-1) s / sqrt(n)
  (the 95 % interval of the mean);
- comfort and ride columns: the mean over runs of each run's value (cosim.metrics).

Paired comparisons (NNMPC against each baseline run with the same settings, by seed): over the
seeds both ran, the pairs are the seeds both succeeded on; per measure (completion, merge time)
the means over the pairs, the reduction ``1 - mean_nnmpc / mean_baseline`` (the paper's "27 %
shorter" is 1 - 42.29 / 57.88), the median of the differences ``nnmpc - baseline``, how many
pairs NNMPC finished sooner, and the two-sided Wilcoxon signed-rank p-value of the differences
(scipy; none below 6 pairs, where even the most extreme ranks give p > 0.05).

Ablation (NNMPC configurations by ``planner.profile`` / ``add`` / ``drop``): per scenario and
over all scenarios, success and collision %, mean merge and completion time over the successes
and the mean jerk and steering reversals; and each configuration against the paper profile
alone, paired by (scenario, seed) over all scenarios: the difference of the successes, and
the median difference and Wilcoxon p of merge and completion time over the pairs both
succeeded on.

Table III: success % per noise scale with the other noise switched off (scale 0, the paper's
protocol), or at scale 1 where the batch ran no run with it off.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import binomtest, wilcoxon  # noqa: E402
from scipy.stats import t as t_dist  # noqa: E402

from cosim.studies.behaviour import (  # noqa: E402
    merge_gap_section,
    prediction_error_section,
    save_figure,
)
from cosim.studies.store import HISTORY, read_paths, read_results  # noqa: E402
from cosim.views.plot import OUTCOME_COLOURS  # noqa: E402
from nnmpc.safe_write import save_figure_as, write_own  # noqa: E402

PAPER_PLANNERS = {"nnmpc": "Ours", "game-tree": "Game tree", "probabilistic": "Probabilistic"}
COMFORT = {  # our column -> the paper's heading (its "angular" columns are the steering's)
    "brake_avg": "Brake avg",
    "throttle_avg": "Thr. avg",
    "accel_max": "Acc. max",
    "brake_jerk_avg": "Brake jerk avg",
    "throttle_jerk_avg": "Thr. jerk avg",
    "ang_acc_avg": "Ang. acc. avg",
    "ang_acc_max": "Ang. acc. max",
    "ang_jerk_avg": "Ang. jerk avg",
    "ang_jerk_max": "Ang. jerk max",
}
RIDE = {  # ride figures (SI, cosim.metrics.ride_metrics) -> heading
    "steer_reversals_per_s": "Steer reversals [1/s]",
    "steer_rate_p99_rad_s": "Steer rate p99 [rad/s]",
    "steer_rate_max_rad_s": "Steer rate max [rad/s]",
    "jerk_mean_m_s3": "Jerk mean [m/s^3]",
    "jerk_p95_m_s3": "Jerk p95 [m/s^3]",
}
# The paper's Table I (CARLA): runs, time [s], success / collision / timeout %, then COMFORT.
# fmt: off
PAPER_TABLE_I: dict[tuple[str, str], tuple[float, ...]] = {
    ("nnmpc", "coop-sparse"):
        (100, 42.29, 100, 0, 0, -0.215, 0.175, 0.675, -0.175, 0.18, 0.41, 2.61, 0.375, 3.845),
    ("nnmpc", "coop-dense"):
        (100, 40.875, 100, 0, 0, -0.205, 0.195, 0.825, -0.185, 0.17, 0.385, 2.46, 0.355, 3.345),
    ("nnmpc", "agg-sparse"):
        (100, 41.065, 100, 0, 0, -0.18, 0.175, 0.765, -0.165, 0.15, 0.41, 2.705, 0.37, 3.145),
    ("nnmpc", "agg-dense"):
        (100, 40.01, 100, 0, 0, -0.2, 0.17, 0.73, -0.17, 0.17, 0.46, 2.845, 0.43, 4.28),
    ("game-tree", "coop-sparse"):
        (50, 57.88, 100, 0, 0, -0.1, 0.11, 0.58, -0.09, 0.08, 0.52, 4.31, 0.42, 5.42),
    ("game-tree", "coop-dense"):
        (50, 51.44, 96, 4, 0, -0.11, 0.08, 0.53, -0.06, 0.08, 0.53, 3.92, 0.42, 5.75),
    ("game-tree", "agg-sparse"):
        (50, 48.87, 96, 4, 0, -0.13, 0.12, 0.6, -0.1, 0.09, 0.57, 4.32, 0.46, 5.46),
    ("game-tree", "agg-dense"):
        (50, 51.58, 98, 2, 0, -0.14, 0.07, 0.53, -0.06, 0.08, 0.51, 3.98, 0.4, 5.68),
    ("probabilistic", "coop-sparse"):
        (50, 42.34, 100, 0, 0, -0.18, 0.19, 0.81, -0.18, 0.16, 0.73, 4.18, 0.61, 4.27),
    ("probabilistic", "coop-dense"):
        (50, 46.16, 100, 0, 0, -0.18, 0.18, 0.79, -0.18, 0.15, 0.62, 3.66, 0.5, 4.02),
    ("probabilistic", "agg-sparse"):
        (50, 41.21, 96, 4, 0, -0.18, 0.2, 0.91, -0.18, 0.16, 0.86, 4.65, 0.74, 5.44),
    ("probabilistic", "agg-dense"):
        (50, 45.21, 98, 0, 2, -0.17, 0.18, 0.83, -0.18, 0.15, 0.62, 3.61, 0.62, 5.07),
}
# fmt: on
# The paper's Table III: NNMPC success % in agg-dense per noise scale.
PAPER_TABLE_III = {
    "localization_scale": {1.0: 95, 2.0: 85, 5.0: 60},
    "perception_scale": {1.0: 100, 2.0: 95, 5.0: 95},
}
NOISE = {"localization_scale": "localisation", "perception_scale": "perception"}


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval [%] of a proportion of ``k`` successes in ``n`` runs (scipy)."""
    if n == 0:
        return math.nan, math.nan
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return 100 * ci.low, 100 * ci.high


def mean_ci(x: pd.Series) -> tuple[float, float]:
    """Mean and 95 % half-width of the non-missing values of ``x``."""
    x = pd.to_numeric(x, errors="coerce").dropna()
    if len(x) == 0:
        return math.nan, math.nan
    # Student's t: the successful runs of a cell can be few.
    half = (
        t_dist.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
        if len(x) > 1
        else math.nan
    )
    return float(x.mean()), float(half)


def varied_columns(df: pd.DataFrame) -> list[str]:
    """Parameters that take more than one value in ``df``: the noise scales and ``--set`` keys."""
    cols = [c for c in ("localization_scale", "perception_scale") if c in df]
    noise = {f"sensors.{c}" for c in cols}  # already there as the resolved scales
    cols += [c for c in df.columns if "." in c and c not in noise]
    return [c for c in cols if df[c].nunique(dropna=False) > 1]  # a missing value is "default"


# Critical values of the surrogate safety measures (common choices in the SSM literature).
TTC_CRITICAL = 1.5  # [s]
DRAC_CRITICAL = 3.35  # [m/s^2]


def _safety(g: pd.DataFrame) -> dict:
    """The SSM columns of one Table I row: medians over the runs that have a value, and the
    share of all runs beyond the critical values (``cosim.ssm``)."""

    def col(name: str) -> pd.Series:
        return pd.to_numeric(g.get(name, pd.Series(dtype=float)), errors="coerce")

    ttc, drac, pet = col("ttc_min_s"), col("drac_max_m_s2"), col("pet_min_s")
    foe = g.get("ttc_min_foe", pd.Series(dtype=object))
    n = max(len(g), 1)
    return {
        "ttc_min": float(ttc.median()) if ttc.notna().any() else math.nan,
        "ttc_low": 100.0 * float((ttc < TTC_CRITICAL).sum()) / n,
        "ttc_broken": 100.0 * float((foe[ttc.notna()] == "broken").mean()) if ttc.notna().any()
        else math.nan,
        "drac_max": float(drac.median()) if drac.notna().any() else math.nan,
        "drac_high": 100.0 * float((drac > DRAC_CRITICAL).sum()) / n,
        "pet_min": float(pet.median()) if pet.notna().any() else math.nan,
        "pet_n": int(pet.notna().sum()),
    }  # fmt: skip


def table_one(df: pd.DataFrame) -> pd.DataFrame:
    """One row per planner x scenario x varied parameter values (the paper's Table I layout)."""
    keys = ["planner", "scenario", *varied_columns(df)]
    rows = []
    for values, g in df.groupby(keys, sort=False, dropna=False):
        out = dict(zip(keys, values if isinstance(values, tuple) else (values,), strict=True))
        n = len(g)
        ok = g["outcome"] == "success"
        out["runs"] = n
        succ = g[ok]
        out["time"], out["time_ci"] = mean_ci(succ.get("completion_time_s", pd.Series()))
        out["merge"], out["merge_ci"] = mean_ci(succ.get("time_to_merge_s", pd.Series()))
        for outcome in ("success", "collision", "timeout", "error"):
            out[outcome] = 100.0 * (g["outcome"] == outcome).mean()
        out["success_lo"], out["success_hi"] = wilson(int(ok.sum()), n)
        for col in (*COMFORT, *RIDE):
            out[col] = mean_ci(g[col])[0] if col in g else math.nan
        p99 = pd.to_numeric(g.get("steer_rate_p99_rad_s", pd.Series()), errors="coerce")
        out["steer_rate_p99_worst"] = float(p99.max()) if p99.notna().any() else math.nan
        out.update(_safety(g))
        rows.append(out)
    return pd.DataFrame(rows)


# Keys only NNMPC reads: its runs are paired with baselines whatever their values.
NNMPC_ONLY = ("planner.predictor", "planner.model")  # (add / drop switch the baselines' too)
# The profile's keys, and the baselines that read none of them (methods of their own, not built
# on the NNMPC): those pair with every NNMPC profile, whatever the keys say.
PROFILE_KEYS = ("planner.profile", "planner.add", "planner.drop")
PROFILE_FREE = ("game-tree", "probabilistic", "ppo", "sumo", "keep-lane")
PAIRED_MEASURES = {"completion_time_s": "Completion time", "time_to_merge_s": "Merge time"}


def _same(a, b) -> bool:
    """Equal, a missing value ("default") matching only another missing value."""
    if pd.isna(a) or pd.isna(b):
        return bool(pd.isna(a) and pd.isna(b))
    return bool(a == b)


def _group_label(planner: str, conf: dict) -> str:
    """The planner and the varied values it sets: ``nnmpc profile=paper predictor=cv`` (a
    value the row does not set, NaN, is left out)."""
    return planner + "".join(
        f" {c.split('.')[-1]}={f'{v:g}' if isinstance(v, float) else v}"
        for c, v in conf.items()
        if v is not None and not pd.isna(v)
    )


# Paired differences are rounded to this many decimals: times are multiples of the 0.05 s
# step, and without it float noise split equal differences into different ranks and made some
# zero differences count as sooner or later.
DIFF_DECIMALS = 6


def _paired_diff(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x - y per pair, rounded to ``DIFF_DECIMALS``."""
    return np.round(x - y, DIFF_DECIMALS)


def _wilcoxon_p(diff: np.ndarray) -> float:
    if len(diff) < 6 or np.all(diff == 0):
        return math.nan
    try:
        return float(wilcoxon(diff).pvalue)
    except ValueError:  # scipy's refusal of a degenerate sample
        return math.nan


# A lost early merge: the baseline merged within this [s] of the start and the NNMPC this much
# [s] or more later (a gap the baseline took and the NNMPC refused).
EARLY_MERGE_S = 6.0
LOST_MERGE_S = 15.0


def holm(p: np.ndarray) -> np.ndarray:
    """Holm's step-down adjustment of the p-values ``p`` (m,) of one family of tests (NaN
    entries are not tests): the k-th smallest of the m' finite ones becomes
    max_{j <= k} min(1, (m' - j + 1) p_(j))."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    if not len(ok):
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    m = len(order)
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(scaled)
    return out


def paired_table(df: pd.DataFrame) -> pd.DataFrame | None:
    """NNMPC against each baseline, paired by seed, per measure in ``PAIRED_MEASURES``.

    Groups: planner x scenario x the varied columns.  Every NNMPC group is compared with every
    other planner's group of its scenario whose varied columns are equal (missing = default)
    except the ``NNMPC_ONLY`` keys.  Columns: scenario, nnmpc, baseline (labels), measure,
    n_seeds (seeds both ran), nnmpc_successes, baseline_successes (on those seeds), n (pairs:
    both succeeded and have the measure), nnmpc_mean, baseline_mean (over the pairs),
    reduction, median_diff (nnmpc - baseline), sooner, later, p (Wilcoxon, two-sided),
    p_holm (Holm-adjusted over every test of the table: one family) and, for the merge time,
    lost_early (pairs the baseline merged within ``EARLY_MERGE_S`` and the NNMPC
    ``LOST_MERGE_S`` or more later).  None when no NNMPC group has a baseline to pair with.
    """
    varied = varied_columns(df)
    match = [c for c in varied if c not in NNMPC_ONLY]
    keys = ["planner", "scenario", *varied]
    groups = []
    for values, g in df.groupby(keys, sort=False, dropna=False):
        conf = dict(zip(keys, values if isinstance(values, tuple) else (values,), strict=True))
        # one run per seed in a group; a repeated seed (a merged batch) counts once
        groups.append((conf, g.drop_duplicates("seed").set_index("seed")))
    rows = []
    for nn_conf, nn in groups:
        if nn_conf["planner"] != "nnmpc":
            continue
        for base_conf, base in groups:
            if base_conf["planner"] == "nnmpc" or base_conf["scenario"] != nn_conf["scenario"]:
                continue
            free = base_conf["planner"] in PROFILE_FREE
            if not all(
                _same(nn_conf[c], base_conf[c]) for c in match if not (free and c in PROFILE_KEYS)
            ):
                continue
            seeds = nn.index.intersection(base.index)
            if not len(seeds):
                continue
            a, b = nn.loc[seeds], base.loc[seeds]
            ok_a, ok_b = a["outcome"] == "success", b["outcome"] == "success"
            for col, measure in PAIRED_MEASURES.items():
                if col not in df:
                    continue
                x, y = _pair_values(a[col], b[col], ok_a & ok_b)
                diff = _paired_diff(x, y)
                mean_x = float(x.mean()) if len(x) else math.nan
                mean_y = float(y.mean()) if len(y) else math.nan
                rows.append(
                    {"scenario": nn_conf["scenario"],
                     "nnmpc": _group_label("nnmpc", {c: nn_conf[c] for c in varied}),
                     "baseline": _group_label(base_conf["planner"],
                                              {c: base_conf[c] for c in varied}),
                     "measure": measure, "n_seeds": len(seeds),
                     "nnmpc_successes": int(ok_a.sum()), "baseline_successes": int(ok_b.sum()),
                     "n": len(diff), "nnmpc_mean": mean_x, "baseline_mean": mean_y,
                     "reduction": 1.0 - mean_x / mean_y if mean_y else math.nan,
                     "median_diff": float(np.median(diff)) if len(diff) else math.nan,
                     "sooner": int((diff < 0).sum()), "later": int((diff > 0).sum()),
                     "p": _wilcoxon_p(diff),
                     "lost_early": int(((y <= EARLY_MERGE_S) & (diff >= LOST_MERGE_S)).sum())
                     if col == "time_to_merge_s" else math.nan}
                )  # fmt: skip
    if not rows:
        return None
    out = pd.DataFrame(rows)
    out["p_holm"] = holm(out["p"].to_numpy())
    return out


def _p_fmt(p: float) -> str:
    if not math.isfinite(p):
        return "-"
    return f"{p:.3f}" if p >= 0.001 else f"{p:.0e}"


def _paired_md(pt: pd.DataFrame) -> str:
    """One markdown table per measure."""
    header = ["Scenario", "NNMPC", "Baseline", "Seeds", "Succ. NNMPC / baseline", "Pairs n",
              "NNMPC [s]", "Baseline [s]", "Reduction %", "Median diff [s]", "Sooner / later",
              "Wilcoxon p", "Holm p"]  # fmt: skip
    blocks = []
    for measure, g in pt.groupby("measure", sort=False):
        merge = g["lost_early"].notna().all()
        rows = [
            [r["scenario"], r["nnmpc"], r["baseline"], str(r["n_seeds"]),
             f"{r['nnmpc_successes']} / {r['baseline_successes']}", str(r["n"]),
             _fmt(r["nnmpc_mean"], 2), _fmt(r["baseline_mean"], 2),
             _fmt(100.0 * r["reduction"]), _fmt(r["median_diff"], 2),
             f"{r['sooner']} / {r['later']}", _p_fmt(r["p"]), _p_fmt(r["p_holm"])]
            + ([str(int(r["lost_early"]))] if merge else [])
            for r in g.to_dict("records")
        ]  # fmt: skip
        head = header + (["Lost early merges"] if merge else [])
        blocks.append(f"**{measure}**\n\n" + markdown_table(head, rows))
    return "\n\n".join(blocks)


PLANNER_SWITCHES = ("planner.profile", "planner.add", "planner.drop")  # nnmpc.profiles
ALL_SCENARIOS = "all"  # the scenario of ablation_table's aggregate rows
ABLATION_RIDE = ("jerk_mean_m_s3", "steer_reversals_per_s")  # RIDE columns of the ablation


def _added(conf: dict) -> list[str]:
    return [a for a in conf.get("planner.add", "").split(",") if a]


def _ablation_configs(df: pd.DataFrame) -> list[tuple[dict, str, pd.DataFrame]]:
    """The NNMPC configurations (the ``PLANNER_SWITCHES`` values, a missing one as "") in the
    order the batch first ran them: (switches, label, runs).

    Label: the profile ("extended" where unset), " + " and what it adds, " - " and what it
    drops; but "+ name" where the row adds exactly one extension to the row before it in a
    cumulative ablation (add=a, then add=a,b, ...): a row that extends the row before by one
    extension, with the same profile and drop, and is two or more extensions long or extended
    in turn by the next row (so the paper profile plus one extension, then plus another one,
    reads "paper + a", "paper + b")."""
    keys = [c for c in PLANNER_SWITCHES if c in df]
    if not keys:
        return []
    # a varied predictor or model is another configuration too (Table I's constant velocity)
    keys += [c for c in NNMPC_ONLY if c in varied_columns(df)]
    nn = df[df["planner"] == "nnmpc"].copy()
    for c in keys:
        nn[c] = nn[c].fillna("").astype(str)
    confs, runs = [], []
    for values, g in nn.groupby(keys, sort=False):
        values = values if isinstance(values, tuple) else (values,)
        confs.append(dict(zip(keys, values, strict=True)))
        runs.append(g)

    def step(i: int) -> bool:  # row i adds one extension to row i - 1
        if not 0 < i < len(confs):
            return False
        now, before = confs[i], confs[i - 1]
        same = all(now.get(k) == before.get(k) for k in ("planner.profile", "planner.drop"))
        return same and bool(_added(now)) and _added(now)[:-1] == _added(before)

    out = []
    for i, (conf, g) in enumerate(zip(confs, runs, strict=True)):
        added = _added(conf)
        if step(i) and (len(added) > 1 or step(i + 1)):
            label = f"+ {added[-1]}"
        else:
            label = (conf.get("planner.profile") or "extended") + (
                " + " + ", ".join(added) if added else ""
            )
        if conf.get("planner.drop"):
            label += " - " + conf["planner.drop"].replace(",", ", ")
        label += "".join(f" ({c.split('.')[-1]}={conf[c]})" for c in NNMPC_ONLY if conf.get(c))
        out.append((conf, label, g))
    return out


def ablation_table(df: pd.DataFrame) -> pd.DataFrame | None:
    """One row per NNMPC configuration (``_ablation_configs``: order and ``label``) and
    scenario, and where the batch ran more than one scenario a row with scenario "all" over
    all of the configuration's runs: runs, success and collision %, the mean time to merge
    (``merge``) and completion time (``completion``) [s] over the successful runs, and the
    ``ABLATION_RIDE`` means over the runs with a value.  None when the batch varies none of
    the switches."""
    keys = [c for c in PLANNER_SWITCHES if c in df]
    if not set(keys) & set(varied_columns(df)):
        return None

    def stats(label: str, scenario: str, h: pd.DataFrame) -> dict:
        ok = h["outcome"] == "success"
        out = {"label": label, "scenario": scenario, "runs": len(h),
               "success": 100.0 * ok.mean(),
               "collision": 100.0 * (h["outcome"] == "collision").mean()}  # fmt: skip
        for col, name in (("time_to_merge_s", "merge"), ("completion_time_s", "completion")):
            out[name] = mean_ci(h.loc[ok, col])[0] if col in h and ok.any() else math.nan
        for col in ABLATION_RIDE:
            out[col] = mean_ci(h[col])[0] if col in h else math.nan
        return out

    several = df.loc[df["planner"] == "nnmpc", "scenario"].nunique() > 1
    rows = []
    for _, label, g in _ablation_configs(df):
        rows += [stats(label, s, h) for s, h in g.groupby("scenario", sort=False)]
        if several:
            rows.append(stats(label, ALL_SCENARIOS, g))
    return pd.DataFrame(rows)


def _pair_values(x: pd.Series, y: pd.Series, ok: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """``x`` and ``y`` (one measure of two aligned sets of runs) where both runs succeeded
    (``ok``) and have a value: the pairs of a paired comparison."""
    x, y = pd.to_numeric(x, errors="coerce"), pd.to_numeric(y, errors="coerce")
    both = ok & x.notna() & y.notna()
    return x[both].to_numpy(float), y[both].to_numpy(float)


def ablation_paired(df: pd.DataFrame) -> pd.DataFrame | None:
    """Every NNMPC configuration (``_ablation_configs``) against the paper profile alone
    (``planner.profile=paper``, no add or drop), paired by run over all scenarios together:
    a pair is a (scenario, seed) both ran, with the same values of any other varied column.

    Columns: label, n_seeds (the common runs), successes, paper_successes (on those),
    success_diff (successes - paper_successes), n_pairs (both succeeded), per measure (merge:
    ``time_to_merge_s``, completion: ``completion_time_s``) ``{measure}_diff_median`` (median
    of configuration - paper over the pairs with a value) and ``{measure}_p`` (two-sided
    Wilcoxon signed-rank, ``_wilcoxon_p``), and the ``ABLATION_RIDE`` means over all of the
    configuration's runs and, as ``paper_{column}``, over all of the paper profile's.  None
    when there is no paper-profile row or nothing else to compare with it."""
    configs = _ablation_configs(df)
    base = next(
        (g for conf, _, g in configs
         if conf.get("planner.profile") == "paper"
         and not any(conf.get(c) for c in ("planner.add", "planner.drop", *NNMPC_ONLY))),
        None,
    )  # fmt: skip
    if base is None:
        return None
    on = ["scenario", "seed", *(c for c in varied_columns(df) if c not in PLANNER_SWITCHES)]
    measures = {"merge": "time_to_merge_s", "completion": "completion_time_s"}
    cols = [*on, "outcome", *(c for c in measures.values() if c in df)]
    # one run per pair key; a repeated one (a merged batch) counts once
    paper = base.drop_duplicates(on)[cols]
    rows = []
    for _, label, g in configs:
        if g is base:
            continue
        m = g.drop_duplicates(on)[cols].merge(paper, on=on, suffixes=("", "_paper"))
        if m.empty:  # nothing in common (another predictor than the paper profile's runs)
            continue
        ok, ok_paper = m["outcome"] == "success", m["outcome_paper"] == "success"
        row = {"label": label, "n_seeds": len(m), "successes": int(ok.sum()),
               "paper_successes": int(ok_paper.sum()),
               "success_diff": int(ok.sum() - ok_paper.sum()),
               "n_pairs": int((ok & ok_paper).sum())}  # fmt: skip
        for name, col in measures.items():
            if col in m:
                x, y = _pair_values(m[col], m[f"{col}_paper"], ok & ok_paper)
            else:
                x = y = np.array([])
            diff = _paired_diff(x, y)
            row[f"{name}_diff_median"] = float(np.median(diff)) if len(diff) else math.nan
            row[f"{name}_p"] = _wilcoxon_p(diff)
        for col in ABLATION_RIDE:
            row[col] = mean_ci(g[col])[0] if col in g else math.nan
            row[f"paper_{col}"] = mean_ci(base[col])[0] if col in base else math.nan
        rows.append(row)
    return pd.DataFrame(rows) if rows else None


def _ablation_md(ab: pd.DataFrame) -> str:
    scenarios = [s for s in dict.fromkeys(ab["scenario"]) if s != ALL_SCENARIOS]
    if (ab["scenario"] == ALL_SCENARIOS).any():
        scenarios.append(ALL_SCENARIOS)  # last
    header = ["Configuration"] + [
        f"{'all scenarios' if s == ALL_SCENARIOS else s}: "
        "succ. % / coll. % / merge [s] / completion [s]"
        for s in scenarios
    ]
    rows = []
    for label, g in ab.groupby("label", sort=False):
        cells = [label]
        for s in scenarios:
            hit = g[g["scenario"] == s]
            if len(hit):
                h = hit.iloc[0]
                cells.append(
                    f"{h['success']:.0f} / {h['collision']:.0f} / {_fmt(h['merge'])}"
                    f" / {_fmt(h['completion'])}"
                )
            else:
                cells.append("-")
        rows.append(cells)
    return markdown_table(header, rows)


def _ablation_paired_md(ap: pd.DataFrame) -> str:
    """The first row: the paper profile's ride means, for reference."""
    header = ["Configuration", "Pairs n", "Successes (config − paper)", "Merge median diff [s]",
              "Merge p", "Completion median diff [s]", "Completion p", "Jerk mean [m/s^3]",
              "Steer reversals [1/s]"]  # fmt: skip
    first = ap.iloc[0]
    rows = [["paper (reference)", "-", "-", "-", "-", "-", "-",
             *(_fmt(first[f"paper_{c}"], 2) for c in ABLATION_RIDE)]]  # fmt: skip
    rows += [
        [r["label"], str(r["n_pairs"]),
         f"{r['success_diff']:+d} ({r['successes']} / {r['paper_successes']})",
         _fmt(r["merge_diff_median"], 2, sign=True), _p_fmt(r["merge_p"]),
         _fmt(r["completion_diff_median"], 2, sign=True), _p_fmt(r["completion_p"]),
         *(_fmt(r[c], 2) for c in ABLATION_RIDE)]
        for r in ap.to_dict("records")
    ]  # fmt: skip
    return markdown_table(header, rows)


def _fmt(x, digits: int = 1, sign: bool = False) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:{'+' if sign else ''}.{digits}f}"
    return str(x)


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub table padded to equal column widths, readable as plain text too (pandas'
    ``to_markdown``, through tabulate)."""
    table = pd.DataFrame(rows, columns=header, dtype=str)
    return table.to_markdown(index=False, tablefmt="github", disable_numparse=True)


SAFETY_HEADER = [
    "TTC min [s] (median)", f"Runs TTC < {TTC_CRITICAL:g} s %", "TTC min with the broken car %",
    "DRAC max [m/s²] (median)", f"Runs DRAC > {DRAC_CRITICAL:g} m/s² %", "PET min [s] (median)",
    "Runs with a PET",
]  # fmt: skip


def _safety_md(t1: pd.DataFrame, extra: list[str]) -> str:
    """Table I's safety columns (SUMO's SSM device on the ego) as a markdown table."""
    rows = [
        [r["planner"], r["scenario"], *(_fmt(r[c], 3) for c in extra),
         _fmt(r["ttc_min"], 2), _fmt(r["ttc_low"], 0), _fmt(r["ttc_broken"], 0),
         _fmt(r["drac_max"], 2), _fmt(r["drac_high"], 0), _fmt(r["pet_min"], 2), str(r["pet_n"])]
        for r in t1.to_dict("records")
    ]  # fmt: skip
    return markdown_table(["Planner", "Scenario", *extra, *SAFETY_HEADER], rows)


def _table_one_md(t1: pd.DataFrame, extra: list[str]) -> tuple[str, str, str]:
    """Table I as three markdown tables: outcomes and times, the comfort columns, the ride."""
    head = ["Planner", "Scenario", *extra]
    outcomes = [*head, "Runs", "Time [s]", "Paper time", "Merge [s]", "Succ. %",
                "Succ. 95 % CI", "Paper succ.", "Coll. %", "Timeout %", "Error %"]  # fmt: skip
    comfort = [*head, *COMFORT.values()]
    ride = [*head, *RIDE.values(), "Worst run's p99 [rad/s]"]
    rows, comfort_rows, ride_rows = [], [], []
    for r in t1.to_dict("records"):
        paper = PAPER_TABLE_I.get((r["planner"], r["scenario"]))
        key = [r["planner"], r["scenario"], *(_fmt(r[c], 3) for c in extra)]
        rows.append(
            [*key, str(r["runs"]),
             f"{_fmt(r['time'])} ± {_fmt(r['time_ci'])}", _fmt(paper[1] if paper else None),
             f"{_fmt(r['merge'])} ± {_fmt(r['merge_ci'])}", _fmt(r["success"], 0),
             f"{_fmt(r['success_lo'], 0)}-{_fmt(r['success_hi'], 0)}",
             _fmt(float(paper[2]) if paper else None, 0), _fmt(r["collision"], 0),
             _fmt(r["timeout"], 0), _fmt(r["error"], 0)]
        )  # fmt: skip
        comfort_rows.append([*key, *(_fmt(r[c], 3) for c in COMFORT)])
        ride_rows.append([*key, *(_fmt(r[c], 2) for c in (*RIDE, "steer_rate_p99_worst"))])
    return (
        markdown_table(outcomes, rows),
        markdown_table(comfort, comfort_rows),
        markdown_table(ride, ride_rows),
    )


def _paper_table_md() -> str:
    header = ["Planner", "Scenario", "Runs", "Time [s]", "Succ. %", "Coll. %", "Timeout %",
              *COMFORT.values()]  # fmt: skip
    rows = [
        [PAPER_PLANNERS[p], s, *(_fmt(float(v), 3 if i >= 5 else (2 if i == 1 else 0))
                                  for i, v in enumerate(vals))]
        for (p, s), vals in PAPER_TABLE_I.items()
    ]  # fmt: skip
    return markdown_table(header, rows)


def table_three(df: pd.DataFrame, extra: list[str] = ()) -> pd.DataFrame | None:
    """Success % per noise kind and scale (the paper's Table III layout), the other scale at 0
    (the paper's protocol: one noise source at a time) where the group has runs with it off,
    else at 1.

    One block per planner x scenario x value of the ``extra`` (other varied) columns.  None
    when neither noise scale varies, or no run has the other scale at 0 or 1.  Columns: group,
    planner, scenario, noise, other_scale, scale, runs, success, success_lo, success_hi, paper.
    """
    if not all(k in df for k in NOISE):
        return None
    if not any(df[k].nunique() > 1 for k in NOISE):
        return None
    extra = [c for c in extra if c not in NOISE]
    rows = []
    for values, g in df.groupby(["planner", "scenario", *extra], sort=False, dropna=False):
        planner, scenario = values[0], values[1]
        group = " / ".join(
            [planner, scenario, *(f"{c}={v}" for c, v in zip(extra, values[2:], strict=True))]
        )  # noqa: E501
        for kind in NOISE:
            other = next(k for k in NOISE if k != kind)
            other_scales = g[other].astype(float)
            # batches from before the protocol had the other noise at 1 only: keep those
            other_at = 0.0 if np.isclose(other_scales, 0.0).any() else 1.0
            sel = g[np.isclose(other_scales, other_at)]
            if np.isclose(sel[kind].astype(float), 0.0).all():
                continue  # this kind is off in every such run: no series of it here
            for scale, h in sel.groupby(sel[kind].astype(float)):
                k = int((h["outcome"] == "success").sum())
                lo, hi = wilson(k, len(h))
                paper = (
                    PAPER_TABLE_III[kind].get(scale)
                    if (planner, scenario) == ("nnmpc", "agg-dense")
                    else None
                )
                rows.append(
                    {"group": group, "planner": planner, "scenario": scenario,
                     "noise": NOISE[kind], "other_scale": other_at, "scale": scale,
                     "runs": len(h),
                     "success": 100.0 * k / len(h), "success_lo": lo, "success_hi": hi,
                     "paper": paper}
                )  # fmt: skip
    return pd.DataFrame(rows) if rows else None


def _table_three_md(t3: pd.DataFrame) -> str:
    blocks = []
    for group, g in t3.groupby("group", sort=False):
        scales = sorted(g["scale"].unique())
        header = ["Noise scale"]
        for kind, other in zip(NOISE.values(), reversed(NOISE.values()), strict=True):
            at = g.loc[g["noise"] == kind, "other_scale"]
            off = f", {other} at {at.iloc[0]:g}" if len(at) else ""
            header += [f"W/ {kind} noise{off}: succ. % (runs)", "95 % CI", "paper"]
        rows = []
        for scale in scales:
            row = [f"{scale:g}x"]
            for kind in NOISE.values():
                hit = g[(g["noise"] == kind) & (g["scale"] == scale)]
                if len(hit):
                    h = hit.iloc[0]
                    ci = f"{h['success_lo']:.0f}-{h['success_hi']:.0f}"
                    row += [f"{h['success']:.0f} ({h['runs']})", ci, _fmt(h["paper"], 0)]
                else:
                    row += ["-", "-", "-"]
            rows.append(row)
        blocks.append(f"**{group}**\n\n" + markdown_table(header, rows))
    return "\n\n".join(blocks)


def _label(r: dict, extra: list[str]) -> str:
    """The configuration of a row, for a figure's legend: as the tables name it, the planner
    and the varied keys this row sets (``nnmpc profile=paper``, never "profile=-")."""
    return _group_label(r["planner"], {c: r.get(c) for c in extra})


SMALL_N = 10  # a mean over fewer successful runs than this says its n in time.png


def _bar_figure(t1: pd.DataFrame, extra: list[str], path: Path, kind: str) -> None:
    """Grouped bars per scenario: success % (Wilson CI) or mean completion time (+- CI)."""
    scenarios = list(dict.fromkeys(t1["scenario"]))
    labels = list(dict.fromkeys(_label(r, extra) for r in t1.to_dict("records")))
    width = 0.8 / max(1, len(labels))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(scenarios) + 0.3 * len(labels)), 3.6))
    notes: list[tuple[float, str]] = []
    for j, label in enumerate(labels):
        xs, ys, errs, refs = [], [], [[], []], []
        for i, sc in enumerate(scenarios):
            hit = [
                r
                for r in t1.to_dict("records")
                if r["scenario"] == sc and _label(r, extra) == label
            ]  # noqa: E501
            if not hit:
                continue
            r = hit[0]
            xs.append(i - 0.4 + width * (j + 0.5))
            paper = PAPER_TABLE_I.get((r["planner"], sc))
            n_ok = int(round(r["runs"] * r["success"] / 100.0))
            if kind == "success":
                ys.append(r["success"])
                # max(0, .): the rounding of an interval that ends at 100 %
                errs[0].append(max(0.0, r["success"] - r["success_lo"]))
                errs[1].append(max(0.0, r["success_hi"] - r["success"]))
                refs.append(paper[2] if paper else np.nan)
                notes.append((xs[-1], "0" if r["success"] == 0 else ""))
            else:
                time = r["time"] if math.isfinite(r["time"]) else 0.0
                ys.append(time)
                ci = 0.0 if not math.isfinite(r["time_ci"]) else r["time_ci"]
                errs[0].append(min(ci, time))  # an interval of a time stops at 0 s
                errs[1].append(ci)
                refs.append(paper[1] if paper else np.nan)
                notes.append((xs[-1], "no success" if n_ok == 0 else
                              f"n={n_ok}" if n_ok < SMALL_N else ""))  # fmt: skip
        bars = ax.bar(xs, ys, width, yerr=errs, capsize=3, label=label)
        colour = bars.patches[0].get_facecolor() if bars.patches else "k"
        ax.plot(xs, refs, "D", color="crimson", ms=5, ls="none")
        # a 0 % bar has no height to see, a mean of few runs should say so: a note at its foot
        for x, note in notes:
            if note:
                ax.text(x, 0, note, ha="center", va="bottom", fontsize=6, rotation=90,
                        color=colour)  # fmt: skip
        notes.clear()
    ax.plot([], [], "D", color="crimson", ms=5, ls="none", label="paper (CARLA)")
    ax.set_xticks(range(len(scenarios)), scenarios)
    if kind == "success":
        ax.set_ylabel("success [%] (95 % CI)")
        ax.set_ylim(0, 105)
    else:
        ax.set_ylabel(f"completion time [s] (95 % CI;\nn successes noted under {SMALL_N})")
        ax.set_ylim(bottom=0)
    save_figure(fig, ax, path)


def _paths_figure(
    df: pd.DataFrame, paths: pd.DataFrame, path: Path, extra: list[str], per_cell: int = 3
) -> None:
    """Sample ego paths (road frame), ``per_cell`` per configuration (planner and the varied
    keys ``extra``, one row each) and scenario: the first failure (lowest seed) if there is
    one, then the first successes, each labelled with its seed and outcome."""
    df = df.assign(_config=[_label(r, extra) for r in df.to_dict("records")])
    planners = list(dict.fromkeys(df["_config"]))
    scenarios = list(dict.fromkeys(df["scenario"]))
    fig, axes = plt.subplots(
        len(planners), len(scenarios), figsize=(3.2 * len(scenarios), 2.2 * len(planners)),
        squeeze=False, sharex=True, sharey=True,
    )  # fmt: skip
    by_key = dict(tuple(paths.groupby("run_key"))) if len(paths) else {}
    for i, pl in enumerate(planners):
        for j, sc in enumerate(scenarios):
            ax = axes[i][j]
            runs = df[(df["_config"] == pl) & (df["scenario"] == sc)].sort_values("seed")
            runs = runs[runs["run_key"].isin(by_key)]
            # The first failure, if any (it shows how the planner fails), then successes.
            failed = runs[runs["outcome"] != "success"].head(1)
            runs = pd.concat([failed, runs[runs["outcome"] == "success"]]).head(per_cell)
            for k, r in enumerate(runs.itertuples()):
                style = ["-", "--", ":", "-."][k % 4]
                p = by_key[r.run_key]
                ax.plot(p["s"], p["d"], color=OUTCOME_COLOURS.get(r.outcome, "grey"), lw=1.2,
                        ls=style, label=f"seed {r.seed}: {r.outcome}")  # fmt: skip
            ax.axvline(0.0, color="k", lw=0.8, ls=":")
            ax.axhline(0.0, color="grey", lw=0.5)
            if i == 0:
                ax.set_title(sc, fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{textwrap.fill(pl, 24)}\nd [m]", fontsize=7)
            if i == len(planners) - 1:
                ax.set_xlabel("s - s_dead_end [m]", fontsize=8)
            if len(runs):
                ax.legend(fontsize=6, loc="upper left")
    title = "Sample ego paths: lateral offset from the source lane vs distance to the dead end"
    # wrapped to the figure's width (one scenario column is 3.2 in wide)
    fig.suptitle(textwrap.fill(title, max(30, int(14 * fig.get_figwidth()))), fontsize=9)
    fig.tight_layout()
    save_figure_as(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _history(folder: Path) -> list[str]:
    """One markdown line per ``cosim batch`` invocation that did runs (``history.jsonl``)."""
    path = folder / HISTORY
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            h = json.loads(line)
        except json.JSONDecodeError:
            continue
        if h.get("ran"):
            out.append(
                f"- {h.get('started', '?')}: `{h.get('command') or '(from Python)'}` - "
                f"{h['ran']} runs ({h.get('failed', 0)} errors) in {h.get('wall_s', 0) / 60:.1f} "
                f"min on {h.get('workers', '?')} {h.get('executor', '')} workers"
                + ("" if h.get("complete", True) else " (interrupted)")
            )
    return out


def _paired_section(df: pd.DataFrame) -> list[str]:
    """The report's "Paired comparisons" lines (none without a pair)."""
    paired = paired_table(df)
    if paired is None:
        return []
    tests = int(paired["p"].notna().sum())
    return [
        "## Paired comparisons",
        "",
        "Each NNMPC configuration against each baseline run on the same scenario with the "
        "same settings (noise scales, profile and extension switches; NNMPC's own predictor "
        "and model aside), paired by seed: a pair is a seed both ran and both succeeded on, "
        "so the means can differ from Table I's. 'Succ.': the successes of each on the seeds "
        "both ran (a planner that fails more leaves fewer pairs). Reduction % = 100 (1 - "
        "NNMPC mean / baseline mean) over the pairs (the paper's 27 % shorter is 1 - 42.29 / "
        "57.88); median diff and 'Sooner / later' (pairs NNMPC took less / more time) are "
        "of NNMPC - baseline per pair; p: two-sided Wilcoxon signed-rank test of those "
        f"differences ('-' under 6 pairs or all equal). This report makes {tests} paired "
        "tests; 'Holm p' is each p adjusted by Holm's step-down method over all of them, "
        "one family. 'Lost early merges': pairs in which the baseline merged within "
        f"{EARLY_MERGE_S:g} s and the NNMPC {LOST_MERGE_S:g} s or more later.",
        "",
        _paired_md(paired),
        "",
        "The baselines: game-tree and probabilistic are the paper's two comparison methods "
        "as their sources describe them (nnmpc.literature): each with its own actions, its "
        "own IDM prediction of the one driver it interacts with, its own collision check "
        "and motion, nothing of the NNMPC's; their Paper columns are the paper's figures "
        "for them. game-tree-rule and probabilistic-rule (nnmpc.baselines) are the same "
        "decision rules on the NNMPC of the same profile: its candidates, safety rules, "
        "terminal set and hand-over, with only the choice differing (an ablation of the "
        "NNMPC's choice, not the paper's comparison). A rule row with planner.profile=paper "
        "runs on the paper profile's candidates and rules.",
        "",
    ]


def _ablation_section(df: pd.DataFrame) -> list[str]:
    """The report's ablation lines: the table and the comparison with the paper profile."""
    ablation = ablation_table(df)
    if ablation is None:
        return []
    lines = [
        "## Ablation: the paper's method and each extension",
        "",
        "NNMPC configurations (``planner.profile``, ``planner.add`` / ``planner.drop``; "
        '"paper + name": the paper profile with that one extension switched on; "+ name": '
        "the row above with that extension switched on, a cumulative ablation): success "
        "and collision %, and the mean time to merge and completion time of the successful "
        "runs, per scenario and over all scenarios.",
        "",
        _ablation_md(ablation),
        "",
    ]
    against = ablation_paired(df)
    if against is not None:
        lines += [
            "**Against the paper profile, paired by seed (all presets)**",
            "",
            "Each configuration against the paper profile alone (``planner.profile=paper``, "
            "no add or drop) on the same scenario and seed, all scenarios pooled: "
            "'Successes' is the difference of the successes on the runs both made "
            "(configuration / paper in brackets), the median differences (configuration - "
            "paper) and the two-sided Wilcoxon signed-rank p ('-' under 6 pairs) are over "
            "the pairs both succeeded on. Jerk and steer reversals: means over all of the "
            "configuration's runs (first row: the paper profile's).",
            "",
            _ablation_paired_md(against),
            "",
        ]
    return lines


def _table_one_section(folder: Path, df: pd.DataFrame, t1: pd.DataFrame, extra: list) -> list:
    """The report's head and its Table I: outcomes, comfort and ride, and the bar figures."""
    table_outcomes, table_comfort, table_ride = _table_one_md(t1, extra)
    wall = pd.to_numeric(df["wall_time_s"], errors="coerce").sum() if "wall_time_s" in df else 0
    seeds = f"{int(df['seed'].min())}-{int(df['seed'].max())}"
    counts = df["outcome"].value_counts().to_dict()
    return [
        f"# Batch report: {folder.name}",
        "",
        f"{len(df)} runs, seeds {seeds}; outcomes: "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + ". Wall time of the runs (sum over workers): "
        + f"{wall / 60:.1f} min.",
        "",
        "## Table I: planners by scenario",
        "",
        "Time and merge: mean over the successful runs ± the 95 % interval half-width. Comfort "
        "columns as the paper defines them: normalised commands (throttle in [0, 1], brake in "
        "[-1, 0], steering in [-1, 1]; 'Ang. acc.' is the steering command's magnitude, in "
        "[0, 1], a 'jerk' the time derivative of its command [1/s], so 'Ang. jerk' is the "
        "steering rate; see cosim.metrics). "
        "'Paper' columns: the paper's Table I, CARLA, for reference.",
        "",
        table_outcomes,
        "",
        "Comfort (means over runs of each run's average or maximum):",
        "",
        table_comfort,
        "",
        "Ride (SI, from the applied commands per 0.05 s tick; means over runs, and the largest "
        "per-run 99th percentile of the steering rate):",
        "",
        table_ride,
        "",
        "Safety (SUMO's SSM device on the ego, every encounter within 50 m: the run's minimum "
        "time to collision, maximum deceleration rate to avoid a crash and minimum "
        "post-encroachment time, which SUMO gives at junctions' conflict areas only; medians "
        "over the runs with a value, shares over all runs; the broken car counts, since the "
        "ego drives up to it):",
        "",
        _safety_md(t1, extra),
        "",
        "![success](success.png)",
        "",
        "![completion time](time.png)",
        "",
    ]


def write_report(folder: Path) -> Path:
    """Write ``report.md`` and its figures into ``folder``; ``ValueError`` if it holds no batch."""
    folder = Path(folder)
    df = read_results(folder)
    paths = read_paths(folder)
    extra = varied_columns(df)
    t1 = table_one(df)
    t3 = table_three(df, extra)
    lines = _table_one_section(folder, df, t1, extra)
    lines += [*_paired_section(df), *_ablation_section(df)]
    lines += prediction_error_section(df, extra, folder, _label, markdown_table)
    lines += merge_gap_section(df, extra, _label, markdown_table)
    if t3 is not None:
        lines += [
            "## Table III: sensitivity to sensor noise",
            "",
            "Success % per noise scale with the other noise switched off (scale 0, the "
            "paper's protocol), or at scale 1 where the batch has no run with it off; each "
            "column's heading says which. Paper: NNMPC in agg-dense.",
            "",
            _table_three_md(t3),
            "",
        ]
    errors = df[df["outcome"] == "error"]
    if len(errors):
        lines += ["## Errors", ""]
        lines += [
            f"- `{r.run_key}`: {str(getattr(r, 'detail', '')).splitlines()[0]}"
            for r in errors.head(20).itertuples()
        ]  # noqa: E501
        lines += [""]
    history = _history(folder)
    if history:
        lines += ["## How it was run", "", *history, ""]
    lines += [
        "## Sample paths",
        "",
        "![sample paths](paths.png)",
        "",
        "## The paper's Table I (CARLA)",
        "",
        _paper_table_md(),
        "",
    ]
    _bar_figure(t1, extra, folder / "success.png", "success")
    _bar_figure(t1, extra, folder / "time.png", "time")
    _paths_figure(df, paths, folder / "paths.png", extra)
    out = folder / "report.md"
    write_own(out, "\n".join(lines))
    return out

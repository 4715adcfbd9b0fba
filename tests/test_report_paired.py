"""The report's paired comparisons and Table III's noise protocol, on synthetic batch tables."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from cosim.studies.report import paired_table, table_three, write_report


def _runs(planner, seeds, times, outcomes=None, scenario="coop-sparse", **cols):
    """One row per seed; a run that did not succeed has no times, as cosim batch writes."""
    outcomes = outcomes or ["success"] * len(seeds)
    rows = []
    for seed, t, outcome in zip(seeds, times, outcomes, strict=True):
        ok = outcome == "success"
        rows.append(
            {"run_key": f"{planner}-{scenario}-{seed}-{sorted(cols.items())}",
             "planner": planner, "scenario": scenario, "seed": seed, "outcome": outcome,
             "completion_time_s": t if ok else math.nan,
             "time_to_merge_s": t / 2 if ok else math.nan,
             "localization_scale": 1.0, "perception_scale": 1.0, **cols}
        )  # fmt: skip
    return rows


def _one(pt: pd.DataFrame, measure: str = "Completion time", **where) -> dict:
    sel = pt[pt["measure"] == measure]
    for k, v in where.items():
        sel = sel[sel[k] == v]
    assert len(sel) == 1, sel
    return sel.iloc[0].to_dict()


def test_pairs_are_the_common_seeds_both_succeeded_on_and_the_reduction_is_of_their_means():
    # nnmpc: seeds 0-7, fails on 3; game tree: seeds 2-9, fails on 5 and 6.
    nn = _runs("nnmpc", range(8), [40.0 + s for s in range(8)],
               ["success"] * 3 + ["collision"] + ["success"] * 4)  # fmt: skip
    gt = _runs("game-tree", range(2, 10), [60.0 - s for s in range(2, 10)],
               ["success"] * 3 + ["timeout", "collision"] + ["success"] * 3)  # fmt: skip
    pt = paired_table(pd.DataFrame(nn + gt))
    r = _one(pt)
    assert (r["nnmpc"], r["baseline"]) == ("nnmpc", "game-tree")
    assert r["n_seeds"] == 6  # seeds 2-7
    assert (r["nnmpc_successes"], r["baseline_successes"]) == (5, 4)  # on those seeds only
    pairs = [2, 4, 7]  # not 3 (nnmpc failed) nor 5, 6 (game tree failed)
    assert r["n"] == 3
    mean_nn = np.mean([40.0 + s for s in pairs])
    mean_gt = np.mean([60.0 - s for s in pairs])
    assert r["nnmpc_mean"] == pytest.approx(mean_nn)
    assert r["baseline_mean"] == pytest.approx(mean_gt)
    assert r["reduction"] == pytest.approx(1 - mean_nn / mean_gt)
    assert r["median_diff"] == pytest.approx(np.median([(40.0 + s) - (60.0 - s) for s in pairs]))
    assert r["sooner"] == 3
    assert math.isnan(r["p"])  # under 6 pairs
    merge = _one(pt, "Merge time")
    assert merge["n"] == 3 and merge["nnmpc_mean"] == pytest.approx(mean_nn / 2)


def test_the_reduction_is_the_papers_measure():
    nn = _runs("nnmpc", range(6), [42.29] * 6)
    gt = _runs("game-tree", range(6), [57.88] * 6)
    r = _one(paired_table(pd.DataFrame(nn + gt)))
    assert r["reduction"] == pytest.approx(1 - 42.29 / 57.88)
    assert 100 * r["reduction"] == pytest.approx(26.9, abs=0.05)  # the paper's "27 % shorter"
    assert r["sooner"] == 6


def test_the_p_value_is_scipys_wilcoxon_of_the_paired_differences():
    base = [50.0, 52.0, 48.0, 55.0, 51.0, 49.0, 53.0, 47.0]
    diffs = [-3.0, -1.5, 0.5, -4.0, -2.5, 1.0, -6.0, -0.7]
    nn = _runs("nnmpc", range(8), [b + d for b, d in zip(base, diffs, strict=True)])
    pr = _runs("probabilistic", range(8), base)
    r = _one(paired_table(pd.DataFrame(nn + pr)))
    assert r["n"] == 8 and r["sooner"] == 6
    assert r["p"] == pytest.approx(wilcoxon(diffs).pvalue)
    # exact: W+ = 1 + 3 = 4; 7 of the 2^8 sign patterns have W+ <= 4, two-sided 2 * 7 / 256
    assert r["p"] == pytest.approx(2 * 7 / 256)

    same = _runs("nnmpc", range(8), base)  # every difference zero: no test
    assert math.isnan(_one(paired_table(pd.DataFrame(same + pr)))["p"])


def test_profiles_pair_with_the_same_profile_and_nnmpc_only_keys_pair_with_the_default():
    rows = (
        _runs("nnmpc", range(6), [40.0] * 6, **{"planner.profile": "paper"})
        + _runs("nnmpc", range(6), [41.0] * 6)
        + _runs("nnmpc", range(6), [42.0] * 6, **{"planner.predictor": "cv"})
        + _runs("game-tree-rule", range(6), [50.0] * 6, **{"planner.profile": "paper"})
        + _runs("game-tree-rule", range(6), [51.0] * 6)
        # other noise: paired with no NNMPC run here
        + _runs("sumo", range(6), [52.0] * 6, localization_scale=2.0)
        # another scenario: paired with nothing
        + _runs("game-tree-rule", range(6), [53.0] * 6, scenario="agg-dense")
    )
    pt = paired_table(pd.DataFrame(rows))
    got = pt.loc[pt["measure"] == "Completion time", ["nnmpc", "baseline", "baseline_mean"]]
    assert sorted(map(tuple, got.values.tolist())) == [
        ("nnmpc localization_scale=1", "game-tree-rule localization_scale=1", 51.0),
        ("nnmpc localization_scale=1 predictor=cv", "game-tree-rule localization_scale=1", 51.0),
        (
            "nnmpc localization_scale=1 profile=paper",
            "game-tree-rule localization_scale=1 profile=paper",
            50.0,
        ),
    ]
    assert paired_table(pd.DataFrame(rows[:18])) is None  # NNMPC alone: nothing to pair


def test_table_three_takes_the_other_noise_switched_off_where_the_batch_has_it():
    rows = []
    for loc, perc, outcomes in (
        (0.0, 0.0, ["success"] * 2),
        (2.0, 0.0, ["success", "collision"]),
        (0.0, 2.0, ["timeout"] * 2),
        (2.0, 1.0, ["success"] * 2),  # the older protocol's run: not in the table
        (1.0, 2.0, ["success"] * 2),  # ditto
    ):
        for seed, outcome in enumerate(outcomes):
            rows.append(
                {"planner": "nnmpc", "scenario": "agg-dense", "seed": seed, "outcome": outcome,
                 "localization_scale": loc, "perception_scale": perc}
            )  # fmt: skip
    t3 = table_three(pd.DataFrame(rows))
    assert t3[["noise", "other_scale", "scale", "runs", "success"]].values.tolist() == [
        ["localisation", 0.0, 0.0, 2, 100.0],
        ["localisation", 0.0, 2.0, 2, 50.0],
        ["perception", 0.0, 0.0, 2, 100.0],
        ["perception", 0.0, 2.0, 2, 0.0],
    ]
    ones = table_three(pd.DataFrame(rows[6:]))  # only the other-at-1 runs: as before
    assert ones["other_scale"].tolist() == [1.0, 1.0]
    assert ones["scale"].tolist() == [2.0, 2.0]


def test_the_report_has_the_paired_comparisons_after_table_one(tmp_path):
    base = [58.0, 55.0, 60.0, 57.0, 59.0, 56.0, 61.0, 54.0]
    seeds = range(len(base))
    rows = (
        _runs("nnmpc", seeds, [b - 15.0 + 0.5 * s for s, b in enumerate(base)])
        + _runs("game-tree", seeds, base, ["success"] * 7 + ["collision"])
        + _runs("probabilistic", seeds, [b - 14.0 for b in base])
        # localisation noise 2 for NNMPC alone: in Table III, with no baseline to pair with
        + _runs("nnmpc", range(2), [45.0, 46.0], localization_scale=2.0)
    )
    df = pd.DataFrame(rows)
    df.loc[df["localization_scale"] == 1.0, "localization_scale"] = 0.0
    df["perception_scale"] = 0.0
    df.to_parquet(tmp_path / "results.parquet", index=False)
    text = write_report(tmp_path).read_text()
    assert "## Paired comparisons" in text
    assert text.index("## Table I") < text.index("## Paired comparisons")
    assert text.index("## Paired comparisons") < text.index("## Table III")
    section = text[text.index("## Paired comparisons") : text.index("## Table III")]
    assert "**Completion time**" in section and "**Merge time**" in section
    assert "| Reduction %" in section and "Wilcoxon p" in section
    assert "localization_scale=0" in section and "localization_scale=2" not in section
    assert "| 8 / 7 " in section and "| 7 / 0 " in section  # game tree: 7 of the 8 seeds
    tests = int(paired_table(df)["p"].notna().sum())
    assert f"This report makes {tests} paired tests" in section and "| Holm p " in section
    assert "Lost early merges" in section
    assert "W/ localisation noise, perception at 0" in text


def test_equal_time_differences_tie_and_equal_times_are_neither_sooner_nor_later():
    # times on the 0.05 s clock whose float differences are not equal bit for bit
    nn_t = [14.1, 20.1, 33.4, 7.3, 0.3, 12.15, 18.0, 25.25]
    gt_t = [14.05, 20.05, 33.35, 7.25, 0.1 + 0.2, 12.15, 18.0, 25.25]
    assert len({a - b for a, b in zip(nn_t[:4], gt_t[:4], strict=True)}) > 1
    assert nn_t[4] - gt_t[4] < 0  # the same time, less by float noise
    pt = paired_table(
        pd.DataFrame(_runs("nnmpc", range(8), nn_t) + _runs("game-tree", range(8), gt_t))
    )
    r = _one(pt)
    assert r["sooner"] == 0 and r["median_diff"] == pytest.approx(0.025)
    # four equal differences of +0.05 s and four zeros: the test sees four tied ranks
    assert r["p"] == pytest.approx(wilcoxon([0.05] * 4 + [0.0] * 4).pvalue)


def test_figure_labels_name_what_a_row_sets_and_a_planner_that_never_succeeds_still_reports(
    tmp_path,
):
    from cosim.studies.report import _label

    assert _label({"planner": "nnmpc", "planner.profile": float("nan")}, ["planner.profile"]) == (
        "nnmpc"
    )  # not "nnmpc profile=-"
    assert _label({"planner": "nnmpc", "planner.profile": "paper"}, ["planner.profile"]) == (
        "nnmpc profile=paper"
    )
    seeds = range(3)
    rows = _runs("nnmpc", seeds, [40.0, 41.0, 42.0]) + _runs(
        "keep-lane", seeds, [0.0, 0.0, 0.0], ["timeout"] * 3
    )
    df = pd.DataFrame(rows)
    df.to_parquet(tmp_path / "results.parquet", index=False)
    write_report(tmp_path)  # 0 % success and no completion time: bars, notes, no error
    assert (tmp_path / "success.png").stat().st_size > 0 and (tmp_path / "time.png").is_file()


def test_holm_adjusts_the_paired_tests_as_one_family():
    from cosim.studies.report import holm

    p = np.array([0.01, 0.04, np.nan, 0.03, 0.5])
    # sorted finite: 0.01, 0.03, 0.04, 0.5 (m = 4): 0.04, max(0.04, 0.09), max(0.09, 0.08), 0.5
    np.testing.assert_allclose(holm(p), [0.04, 0.09, np.nan, 0.09, 0.5])
    assert np.isnan(holm(np.array([np.nan, np.nan]))).all()
    assert holm(np.array([0.6, 0.7]))[1] == 1.0  # capped at 1


def test_lost_early_merges_count_the_gaps_a_baseline_took_early_and_the_nnmpc_missed():
    # merge = completion / 2 in _runs: the baseline merges at 3 s in every seed; the NNMPC at
    # 3.5 s, or 18 s and 20 s (lost: 15 s or more later), or 10 s (later, not lost)
    nn = _runs("nnmpc", range(8), [7.0, 36.0, 40.0, 20.0, 7.0, 7.0, 7.0, 7.0])
    gt = _runs("game-tree", range(8), [6.0] * 8)
    pt = paired_table(pd.DataFrame(nn + gt))
    merge = _one(pt, "Merge time")
    assert merge["lost_early"] == 2 and merge["later"] == 8 and merge["sooner"] == 0
    assert math.isnan(_one(pt)["lost_early"])  # counted for the merge time only
    assert pt["p_holm"].notna().sum() == pt["p"].notna().sum() == 2
    assert (pt["p_holm"] >= pt["p"]).all()


def test_a_method_of_its_own_pairs_with_every_nnmpc_profile_a_rule_with_its_own():
    seeds = range(8)
    df = pd.DataFrame(
        _runs("nnmpc", seeds, [40.0 + s for s in seeds], **{"planner.profile": "extended"})
        + _runs("nnmpc", seeds, [45.0 + s for s in seeds], **{"planner.profile": "paper"})
        + _runs("game-tree", seeds, [50.0 + s for s in seeds])  # no profile: reads none
        + _runs("game-tree-rule", seeds, [48.0 + s for s in seeds], **{"planner.profile": "paper"})
    )
    pt = paired_table(df)
    pairs = set(zip(pt["nnmpc"], pt["baseline"], strict=True))
    lit = [p for p in pairs if p[1].startswith("game-tree") and "rule" not in p[1]]
    rule = [p for p in pairs if "rule" in p[1]]
    assert len(lit) == 2 and len({p[0] for p in lit}) == 2  # both NNMPC profiles
    assert len(rule) == 1 and "paper" in rule[0][0] and "paper" in rule[0][1]

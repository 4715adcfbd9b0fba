"""The report's ablation: labels, the all-scenarios rows and the pairing with the paper profile,
on synthetic batch tables (no SUMO)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from cosim.studies.report import ablation_paired, ablation_table, write_report

SCENARIOS = ("coop-sparse", "agg-dense")


def _runs(profile, add=None, drop=None, seeds=range(4), scenarios=SCENARIOS, time=None,
          outcome=None, jerk=1.0, reversals=0.5):  # fmt: skip
    """One NNMPC run per scenario and seed; ``time(scenario, seed)`` its completion time (the
    merge at half of it), ``outcome(scenario, seed)`` its outcome (default success).  A run
    that did not succeed has no times, as cosim batch writes."""
    time = time or (lambda sc, s: 20.0 + s)
    outcome = outcome or (lambda sc, s: "success")
    rows = []
    for sc in scenarios:
        for seed in seeds:
            o = outcome(sc, seed)
            t = time(sc, seed) if o == "success" else math.nan
            rows.append(
                {"run_key": f"nnmpc-{sc}-{seed}-{profile}-{add}-{drop}", "planner": "nnmpc",
                 "scenario": sc, "seed": seed, "outcome": o, "completion_time_s": t,
                 "time_to_merge_s": t / 2, "jerk_mean_m_s3": jerk,
                 "steer_reversals_per_s": reversals, "steer_rate_p99_rad_s": 0.1,
                 "localization_scale": 0.0, "perception_scale": 0.0,
                 "planner.profile": profile, "planner.add": add, "planner.drop": drop}
            )  # fmt: skip
    return rows


def _single_adds() -> pd.DataFrame:
    """The ablation as ``make ablation`` runs it: paper, paper + one extension each, default."""
    return pd.DataFrame(
        _runs("paper", outcome=lambda sc, s: "collision" if s == 3 else "success", jerk=2.0)
        + _runs("paper", "variants", time=lambda sc, s: 18.0 + s, jerk=1.5, reversals=0.25)
        + _runs(
            "paper", "nudges", outcome=lambda sc, s: "timeout" if sc == "agg-dense" else "success"
        )  # fmt: skip
        + _runs("extended", time=lambda sc, s: 15.0 + s)
    )


def test_single_extensions_read_paper_plus_name_with_an_all_scenarios_row():
    ab = ablation_table(_single_adds())
    labels = list(dict.fromkeys(ab["label"]))
    assert labels == ["paper", "paper + variants", "paper + nudges", "extended"]
    assert ab.loc[ab["label"] == "paper", "scenario"].tolist() == [*SCENARIOS, "all"]
    paper_all = ab[(ab["label"] == "paper") & (ab["scenario"] == "all")].iloc[0]
    assert paper_all["runs"] == 8
    assert paper_all["success"] == 75.0 and paper_all["collision"] == 25.0
    assert paper_all["completion"] == pytest.approx(21.0)  # seeds 0-2 in both scenarios
    assert paper_all["merge"] == pytest.approx(10.5)
    assert paper_all["jerk_mean_m_s3"] == 2.0 and paper_all["steer_reversals_per_s"] == 0.5
    nudges = ab[ab["label"] == "paper + nudges"].set_index("scenario")
    assert nudges["success"].tolist() == [100.0, 0.0, 50.0]
    assert math.isnan(nudges.loc["agg-dense", "completion"])
    assert nudges.loc["all", "completion"] == pytest.approx(21.5)  # coop-sparse's only


def test_a_cumulative_chain_keeps_its_plus_name_labels():
    df = pd.DataFrame(
        _runs("paper")
        + _runs("paper", "variants")
        + _runs("paper", "variants,nudges")
        + _runs("paper", "variants,nudges,box_gap")
        + _runs("paper", "variants,nudges,box_gap", drop="box_gap")  # not a step: a drop
    )
    labels = list(dict.fromkeys(ablation_table(df)["label"]))
    assert labels == [
        "paper",
        "+ variants",
        "+ nudges",
        "+ box_gap",
        "paper + variants, nudges, box_gap - box_gap",
    ]
    # one scenario: no "all" row (it would repeat the scenario's)
    one = ablation_table(df[df["scenario"] == "agg-dense"])
    assert one["scenario"].unique().tolist() == ["agg-dense"]


def test_against_the_paper_profile_the_differences_are_over_the_pairs_both_succeeded_on():
    seeds = range(6)
    diffs = {("coop-sparse", s): d for s, d in enumerate([-3.0, -1.5, 0.5, -4.0, -2.5, 1.0])}
    diffs |= {("agg-dense", s): d for s, d in enumerate([-6.0, -0.7, 2.0, -1.2, -0.3, -5.0])}
    base = {(sc, s): 40.0 + 3 * s + (5.0 if sc == "agg-dense" else 0.0) for sc, s in diffs}
    paper_fails = {("coop-sparse", 1), ("agg-dense", 4)}
    config_fails = {("agg-dense", 0), ("agg-dense", 4)}
    df = pd.DataFrame(
        _runs("paper", seeds=seeds, time=lambda sc, s: base[sc, s],
              outcome=lambda sc, s: "collision" if (sc, s) in paper_fails else "success")
        + _runs("paper", "variants", seeds=range(1, 8), jerk=3.0,
                time=lambda sc, s: base.get((sc, s), 50.0) + diffs.get((sc, s), 0.0),
                outcome=lambda sc, s: "timeout" if (sc, s) in config_fails else "success")
    )  # fmt: skip
    ap = ablation_paired(df)
    assert ap["label"].tolist() == ["paper + variants"]
    r = ap.iloc[0]
    common = [(sc, s) for sc in SCENARIOS for s in range(1, 6)]  # seeds both ran
    assert r["n_seeds"] == len(common) == 10
    assert r["successes"] == 9 and r["paper_successes"] == 8  # on the common seeds
    assert r["success_diff"] == 1
    pairs = [k for k in common if k not in paper_fails | config_fails]
    assert r["n_pairs"] == len(pairs) == 8
    d = np.array([diffs[k] for k in pairs])
    assert r["completion_diff_median"] == pytest.approx(np.median(d))
    assert r["merge_diff_median"] == pytest.approx(np.median(d / 2))
    assert r["completion_p"] == pytest.approx(wilcoxon(d).pvalue)
    assert r["merge_p"] == pytest.approx(wilcoxon(d / 2).pvalue)
    assert r["jerk_mean_m_s3"] == 3.0 and r["paper_jerk_mean_m_s3"] == 1.0


def test_every_configuration_but_the_paper_profile_is_paired_with_it():
    ap = ablation_paired(_single_adds())
    assert ap["label"].tolist() == ["paper + variants", "paper + nudges", "extended"]
    assert ap["success_diff"].tolist() == [2, -2, 2]  # paper: 6 of 8, seed 3 collides
    assert ap["n_pairs"].tolist() == [6, 3, 6]
    assert ap["completion_diff_median"].tolist() == pytest.approx([-2.0, 0.0, -5.0])
    assert math.isnan(ap["completion_p"].iloc[1])  # under 6 pairs, and all differences 0


def test_no_paper_profile_row_no_paired_table():
    df = _single_adds()
    assert ablation_paired(df[df["planner.add"].notna()]) is None  # paper + one only
    assert ablation_paired(df[df["planner.profile"] == "extended"]) is None
    assert ablation_paired(df.drop(columns=["planner.profile"])) is None
    assert ablation_paired(df[df["planner.profile"] == "paper"].iloc[:0]) is None


def test_the_report_has_both_ablation_tables(tmp_path):
    _single_adds().to_parquet(tmp_path / "results.parquet", index=False)
    text = write_report(tmp_path).read_text()
    section = text[text.index("## Ablation") :]
    section = section[: section.index("\n## ", 1)]
    assert "coop-sparse: succ. % / coll. % / merge [s] / completion [s]" in section
    assert "all scenarios: succ. % / coll. % / merge [s] / completion [s]" in section
    assert "| paper + variants " in section
    assert "| 75 / 25 / 10.5 / 21.0 " in section  # paper, all scenarios
    assert "**Against the paper profile, paired by seed (all presets)**" in section
    paired = section[section.index("**Against") :]
    for heading in ("Pairs n", "Successes (config − paper)", "Merge median diff [s]",
                    "Merge p", "Completion median diff [s]", "Completion p",
                    "Jerk mean [m/s^3]", "Steer reversals [1/s]"):  # fmt: skip
        assert heading in paired
    assert "| paper (reference) " in paired
    assert "| +2 (8 / 6) " in paired and "| -2.00 " in paired
    print(section)  # the tables, for a reader of pytest -s


def test_another_predictor_is_a_configuration_of_its_own_not_pooled_with_the_default():
    """Table I's rows: both profiles with the Social-GAN, the default with constant velocity."""
    cv = pd.DataFrame(_runs("extended", time=lambda sc, s: 30.0 + s)).assign(
        **{"planner.predictor": "cv"}
    )  # fmt: skip
    df = pd.concat([pd.DataFrame(_runs("paper") + _runs("extended", time=lambda sc, s: 16.0)), cv])
    ab = ablation_table(df)
    assert list(dict.fromkeys(ab["label"])) == ["paper", "extended", "extended (predictor=cv)"]
    default_all = ab[(ab["label"] == "extended") & (ab["scenario"] == "all")].iloc[0]
    assert default_all["runs"] == 8 and default_all["completion"] == 16.0
    paired = ablation_paired(df)  # cv has no paper-profile run to pair with
    assert paired["label"].tolist() == ["extended"] and paired["n_pairs"].tolist() == [8]

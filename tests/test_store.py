"""The result store: a run is one appended journal line, folded into the tables at the end."""

from __future__ import annotations

import pandas as pd
import pytest

from cosim.studies.bench import _store_row
from cosim.studies.store import JOURNAL, PATHS, RESULTS, ResultStore, read_paths, read_results


def test_adding_a_run_appends_a_line_and_rewrites_no_table(tmp_path):
    store = ResultStore(tmp_path)
    store.add(*_store_row(0))
    store.flush()

    def written(path):  # what a rewrite changes (reading it changes the access time only)
        st = path.stat()
        return st.st_ino, st.st_size, st.st_mtime_ns

    table = written(tmp_path / RESULTS)
    more = ResultStore(tmp_path)
    for k in (1, 2):
        more.add(*_store_row(k))
    assert written(tmp_path / RESULTS) == table  # untouched while the batch runs
    assert len((tmp_path / JOURNAL).read_text().splitlines()) == 2
    assert sorted(read_results(tmp_path)["seed"]) == [0, 1, 2]  # tables, then the journal
    assert sorted(read_paths(tmp_path).groupby("run_key").size()) == [37, 37, 37]
    more.flush()
    assert not (tmp_path / JOURNAL).exists()
    assert sorted(pd.read_parquet(tmp_path / RESULTS)["seed"]) == [0, 1, 2]
    assert pd.read_parquet(tmp_path / PATHS)["run_key"].nunique() == 3


def test_a_journal_cut_off_mid_line_keeps_its_whole_lines_and_resumes(tmp_path):
    store = ResultStore(tmp_path)
    for k in range(3):
        store.add(*_store_row(k))
    # killed outright while appending the fourth run: half a line, no newline
    with open(tmp_path / JOURNAL, "ab") as fh:
        fh.write(b'{"row": {"run_key": "agg-dense/nnm')
    assert sorted(read_results(tmp_path)["seed"]) == [0, 1, 2]
    again = ResultStore(tmp_path)
    assert len(again.done()) == 3
    again.add(*_store_row(3))  # starts a line of its own
    again.flush()
    assert sorted(pd.read_parquet(tmp_path / RESULTS)["seed"]) == [0, 1, 2, 3]


def test_a_rerun_run_replaces_its_row_and_its_path(tmp_path):
    store = ResultStore(tmp_path)
    store.add(*_store_row(0))
    store.flush()
    row, path = _store_row(0)
    row["outcome"] = "timeout"
    again = ResultStore(tmp_path)
    again.add(row, path.assign(d=1.0))
    again.flush()
    assert list(pd.read_parquet(tmp_path / RESULTS)["outcome"]) == ["timeout"]
    paths = pd.read_parquet(tmp_path / PATHS)
    assert len(paths) == 37 and (paths["d"] == 1.0).all()


def _line(**row) -> str:
    import json

    base = {"run_key": "agg-dense/nnmpc/3/0123456789", "scenario": "agg-dense", "seed": 3,
            "planner": "nnmpc", "outcome": "success", "time_to_merge_s": 4.5}  # fmt: skip
    return json.dumps({"row": {**base, **row}, "path": None}) + "\n"


def test_a_journal_line_that_is_not_an_entry_is_named(tmp_path):
    good = _line()
    cases = [
        (good + "not json\n", 2, "not an object"),
        ('{"row": {}}\n', 1, "seed"),
        ("[1, 2]\n", 1, "not an object"),
        ('{"row": ' + "[" * 100_000 + "]" * 100_000 + "}\n", 1, "not an object"),  # deep
        (_line(run_key=["a"]), 1, "run_key"),
        (_line(run_key="coop-sparse/nnmpc/3/0123456789"), 1, "run_key"),  # another run's key
        (_line(seed=10**30), 1, "seed"),
        (_line(seed=True), 1, "seed"),
        (_line(outcome=None), 1, "outcome"),
        (_line(detail=[[1]]), 1, "plain value"),
        (good + _line(seed=4, run_key="agg-dense/nnmpc/4/0", time_to_merge_s="soon"), 2,
         "'time_to_merge_s' is text"),
    ]  # fmt: skip
    for text, line, why in cases:
        (tmp_path / JOURNAL).write_text(text)
        with pytest.raises(ValueError, match=f"line {line} is not a cosim journal entry: .*{why}"):
            read_results(tmp_path)
        with pytest.raises(ValueError, match=f"line {line}"):
            ResultStore(tmp_path)  # a batch refuses the folder the same way, in one line
    (tmp_path / JOURNAL).write_text(good)
    assert read_results(tmp_path)["seed"].tolist() == [3]


def test_a_run_key_covers_the_contents_of_the_files_the_run_reads(tmp_path):
    import shutil
    from pathlib import Path

    from cosim.rl import POLICY
    from cosim.studies.runs import RunSpec
    from nnmpc.sgan import DEFAULT_MODEL

    model = tmp_path / "mine.pt"
    shutil.copy(DEFAULT_MODEL, model)
    net = Path(__file__).parent / "data" / "nets" / "ramp_merge_2lane.net.xml"
    routes = tmp_path / "demand.rou.xml"
    routes.write_text('<routes><vType id="car"/></routes>')
    fields = (("name", "ramp"), ("net_file", str(net)), ("closed_lane_id", "merging_0"),
              ("closure_pos", 190.0), ("routes_file", str(routes)))  # fmt: skip
    policy = tmp_path / "policy.zip"
    shutil.copy(POLICY, policy)
    specs = {
        model: RunSpec("coop-sparse", "nnmpc", 0, (f"planner.model={model}",)),
        routes: RunSpec("ramp", "sumo", 0, net=fields),
        policy: RunSpec("coop-sparse", "ppo", 0, (f"planner.model={policy}",)),
    }
    before = {path: spec.key for path, spec in specs.items()}
    rule_before = RunSpec("coop-sparse", "game-tree", 0, (f"planner.model={model}",)).key
    assert before == {path: RunSpec(*_fields(spec)).key for path, spec in specs.items()}
    for path in specs:  # the same path, other contents: another run
        with open(path, "ab") as f:
            f.write(b" ")
    after = {path: RunSpec(*_fields(spec)).key for path, spec in specs.items()}
    assert all(after[p] != before[p] for p in specs)
    # a baseline reads no checkpoint: the edited network file leaves its key as it was
    rule = RunSpec("coop-sparse", "game-tree", 0, (f"planner.model={model}",))
    assert rule.key == rule_before


def _fields(spec):
    return spec.scenario, spec.planner, spec.seed, spec.overrides, spec.base, spec.net

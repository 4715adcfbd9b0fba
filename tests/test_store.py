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
    table = (tmp_path / RESULTS).stat()
    more = ResultStore(tmp_path)
    for k in (1, 2):
        more.add(*_store_row(k))
    assert (tmp_path / RESULTS).stat() == table  # untouched while the batch runs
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


def test_a_journal_line_that_is_not_an_entry_is_named(tmp_path):
    for text, line in (('{"row": {"run_key": "a"}}\nnot json\n', 2), ('{"row": {}}\n', 1),
                       ("[1, 2]\n", 1)):  # fmt: skip
        (tmp_path / JOURNAL).write_text(text)
        with pytest.raises(ValueError, match=f"line {line} is not"):
            read_results(tmp_path)

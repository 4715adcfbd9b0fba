"""What cosim writes into a folder it is given: never through a link planted there, never over
what it did not write, and never two writers at once (security round two, items 1, 2, 10)."""

from __future__ import annotations

import fcntl
import os
import re
from pathlib import Path

import pytest

from cosim.cli import main as cosim_main
from cosim.runner import foreign_entries, is_run_file
from cosim.safe_files import open_own
from cosim.studies.batch import run_batch
from cosim.studies.runs import RunSpec
from tests.test_reliability import _call

QUICK = ("--scenario", "agg-dense", "--planner", "keep-lane", "--set", "sim.time_limit=1")


def _victim(tmp_path: Path) -> Path:
    victim = tmp_path / "victim.txt"
    victim.write_text("not cosim's")
    return victim


def test_open_own_refuses_links_and_never_truncates(tmp_path):
    victim = _victim(tmp_path)
    link = tmp_path / "link"
    link.symlink_to(victim)
    for mode in ("lock", "append", "new"):
        with pytest.raises(OSError):
            open_own(link, mode)
    with open_own(tmp_path / "log", "append") as fh:
        fh.write("one\n")
    with open_own(tmp_path / "log", "lock"):
        pass  # reused, not truncated
    assert (tmp_path / "log").read_text() == "one\n" and victim.read_text() == "not cosim's"


BATCH = ("batch", "--scenarios", "agg-dense", "--planners", "keep-lane")
BATCH = (*BATCH, "--set", "sim.time_limit=1")


@pytest.mark.parametrize("name", [".batch.lock", "history.jsonl", "batch.log", "results.parquet"])
def test_a_batch_never_writes_through_a_link_in_its_folder(tmp_path, name):
    out = tmp_path / "study"
    assert _call(cosim_main, *BATCH, "--runs", "1", "--out", str(out))[0] == 0
    victim = _victim(tmp_path)
    (out / name).unlink(missing_ok=True)
    (out / name).symlink_to(victim)
    code, err = _call(cosim_main, *BATCH, "--runs", "2", "--out", str(out))
    assert code == 2 and len(err) == 1 and name in err[0] and "symbolic link" in err[0], err
    assert victim.read_text() == "not cosim's" and (out / name).is_symlink()


def test_the_tables_are_written_beside_a_planted_temporary_link_not_through_it(tmp_path):
    victim = _victim(tmp_path)
    out = tmp_path / "study"
    specs = [RunSpec("agg-dense", "keep-lane", seed, ("sim.time_limit=1",)) for seed in (0, 1)]
    run_batch(specs[:1], out, workers=1, command="test")
    (out / f".results.parquet.tmp-{os.getpid()}").symlink_to(victim)
    df = run_batch(specs, out, workers=1, command="test")
    assert len(df) == 2 and victim.read_text() == "not cosim's"
    assert (out / "results.parquet").is_file() and not (out / "results.parquet").is_symlink()


def test_run_out_replaces_only_a_folder_of_its_own_files(tmp_path):
    out = tmp_path / "run"
    assert _call(cosim_main, "run", *QUICK, "--out", str(out))[0] == 0
    assert not foreign_entries(out, is_run_file)
    # a previous run folder is replaced ...
    assert _call(cosim_main, "run", *QUICK, "--out", str(out))[0] == 0
    # ... but not once it holds anything else: a user's files, a folder, a link
    (out / "Documents").mkdir()
    (out / "Documents" / "thesis.txt").write_text("years of work")
    (out / "id_ed25519").write_text("key")
    code, err = _call(cosim_main, "run", *QUICK, "--out", str(out))
    assert code == 2 and len(err) == 1 and "Documents/" in err[0] and "id_ed25519" in err[0]
    assert (out / "Documents" / "thesis.txt").read_text() == "years of work"
    assert (out / "id_ed25519").read_text() == "key" and (out / "summary.json").is_file()
    (out / "Documents" / "thesis.txt").unlink()
    (out / "Documents").rmdir()
    (out / "id_ed25519").unlink()
    (out / "plot.png").unlink()
    (out / "plot.png").symlink_to(_victim(tmp_path))
    code, err = _call(cosim_main, "run", *QUICK, "--out", str(out))
    assert code == 2 and "plot.png" in err[0]
    assert (tmp_path / "victim.txt").read_text() == "not cosim's"


def test_a_second_run_into_the_same_out_is_refused(tmp_path):
    out = tmp_path / "run"
    with open(tmp_path / ".run.lock", "w") as fh:  # as a first cosim run holds it
        fcntl.flock(fh, fcntl.LOCK_EX)
        code, err = _call(cosim_main, "run", *QUICK, "--out", str(out))
    assert code == 2 and len(err) == 1 and "another cosim run" in err[0], err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.lock"]
    assert _call(cosim_main, "run", *QUICK, "--out", str(out))[0] == 0  # free again
    assert not (tmp_path / ".run.lock").exists()  # the claim is not left behind


def test_replay_runs_from_known_names_not_from_the_folders_configuration(tmp_path):
    from cosim.views.replay import replay

    out = tmp_path / "run"
    assert _call(cosim_main, "run", *QUICK, "--out", str(out))[0] == 0
    victim = _victim(tmp_path)
    planted = (
        (out / "replay.sumocfg")
        .read_text()
        .replace("</configuration>", f'<tripinfo-output value="{victim}"/></configuration>')
    )
    (out / "replay.sumocfg").write_text(planted)
    cmd = replay(out, gui=False)
    assert victim.read_text() == "not cosim's"
    assert not any("replay.sumocfg" in a or "output" in a for a in cmd)
    assert "--device.fcd-replay.file=fcd.xml" in cmd and "--step-length=0.05" in cmd


def test_write_own_replaces_files_and_refuses_links_and_folders(tmp_path):
    from nnmpc.safe_write import write_own

    victim = _victim(tmp_path)
    write_own(tmp_path / "new.txt", "one")
    write_own(tmp_path / "new.txt", b"two")  # a file of ours is replaced
    assert (tmp_path / "new.txt").read_text() == "two"
    (tmp_path / "link").symlink_to(victim)
    (tmp_path / "dir").mkdir()
    for target in ("link", "dir"):
        with pytest.raises(OSError):
            write_own(tmp_path / target, "x")
    assert victim.read_text() == "not cosim's" and (tmp_path / "link").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir", "link", "new.txt", "victim.txt"]


def test_a_checkpoint_and_a_report_are_never_written_through_a_planted_link(tmp_path):
    from nnmpc.sgan import Generator, SGANConfig, save_checkpoint
    from training.train import ARCHITECTURES

    victim = _victim(tmp_path)
    (tmp_path / "best.pt").symlink_to(victim)
    tiny = SGANConfig(**ARCHITECTURES["compact"])
    with pytest.raises(OSError):
        save_checkpoint(tmp_path / "best.pt", tiny, Generator(tiny))
    out = tmp_path / "study"
    assert _call(cosim_main, *BATCH, "--runs", "1", "--out", str(out))[0] == 0
    for name in ("success.png", "report.md"):
        (out / name).unlink(missing_ok=True)
        (out / name).symlink_to(victim)
        code, err = _call(cosim_main, "report", str(out))
        assert code == 2 and len(err) == 1 and name in err[0], err
        (out / name).unlink()
    assert victim.read_text() == "not cosim's"


def test_a_dead_runs_temporary_folder_is_cleaned_by_the_next_run(tmp_path):
    out = tmp_path / "run"
    stale = tmp_path / ".run.tmp-999999999"  # no such process
    stale.mkdir()
    (stale / "trajectories.parquet").write_text("half")
    live = tmp_path / f".run.tmp-{os.getppid()}"  # a live process's: left alone
    live.mkdir()
    assert _call(cosim_main, "run", *QUICK, "--out", str(out), "--quiet")[0] == 0
    assert not stale.exists() and live.is_dir() and (out / "summary.json").is_file()


# Every place the packages write a file, and why it cannot write through a link: a new writer
# must come through nnmpc.safe_write / cosim.safe_files, or be listed here with its reason.
WRITERS = {
    "cosim/runner.py": "into the fresh hidden folder of atomic_dir, renamed over --out",
    "cosim/views/plot.py": "plot.png, into the run's fresh atomic_dir folder",
    "cosim/views/replay.py": "fcd.xml's header, inside the run's fresh atomic_dir folder",
    "cosim/views/animate.py": "a video to a temporary unlinked first, renamed over --out",
    "cosim/studies/bench.py": "a store in a TemporaryDirectory of its own",
    "cosim/studies/store.py": "through open_own (O_NOFOLLOW | O_EXCL), renamed",
    "cosim/safe_files.py": "the helper itself",
    "nnmpc/safe_write.py": "the helper itself",
    "nnmpc/compiled.py": "the compiled kernel's cache, mkstemp then os.replace",
    "nnmpc/sgan.py": "a checkpoint into memory, then write_own",
    "training/dataset.py": "into the dataset's fresh atomic folder",
    "training/ppo.py": "a policy into memory, then write_own",
    "sumo_scenarios/generator.py": "into the scenario cache's fresh build folder",
}
WRITE_CALL = re.compile(
    r"savefig\(|write_text\(|write_bytes\(|to_csv\(|to_parquet\(|torch\.save\(|\.save\("
    r"|open\([^)]*[\"'][wax]b?[\"']"
)


def test_every_writer_is_a_safe_one_or_listed_with_its_reason():
    root = Path(__file__).resolve().parent.parent
    found = set()
    for package in ("cosim", "nnmpc", "training", "sumo_scenarios"):
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            for line in path.read_text().splitlines():
                code = line.split("#", 1)[0]
                if WRITE_CALL.search(code):
                    found.add(rel)
                    assert rel in WRITERS, f"{rel}: {line.strip()} (write it with write_own)"
    assert found == set(WRITERS), set(WRITERS) - found  # the list names no writer that left

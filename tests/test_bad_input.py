"""Bad input, adversarially: every ``--set`` key ``cosim scenarios --json`` lists, with values of
wrong types, extremes, NaN, empty strings and unicode.  Each case either runs, or gives one
line ``cosim: error: ...`` and exit status 2 and leaves no folder behind; never a traceback.

``make test`` draws :data:`EXAMPLES` cases (profile ``default``); ``make test-slow`` runs the
profile ``thorough`` (``HYPOTHESIS_PROFILE=thorough``), many more.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main

EXAMPLES = 60  # about 1 s a case; make test-slow draws 1500
settings.register_profile(
    "default", max_examples=EXAMPLES, deadline=None,
    suppress_health_check=[HealthCheck.too_slow], derandomize=True,
)  # fmt: skip
settings.register_profile(
    "thorough", max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def _keys() -> list[str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["scenarios", "--json"]) == 0
    return sorted(json.loads(out.getvalue())["parameters"])


KEYS = _keys()
VALUES = st.one_of(
    st.sampled_from(
        [
            "",
            " ",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "1e308",
            "-1e308",
            "1e-300",
            "0",
            "-0",
            "-1",
            "1",
            "2",
            "0.5",
            "true",
            "false",
            "None",
            "[1, 2]",
            "{}",
            "1,2",
            "0x10",
            "1_000",
            "9" * 40,
            "ëgo",
            "日本",
            "\u200b",
            "../../etc/passwd",
            "default",
            "cpu",
            "cuda",
        ]
    ),  # fmt: skip
    st.text(max_size=12),
    st.integers(min_value=-(2**64), max_value=2**64).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code
    return code, err.getvalue()


@given(key=st.sampled_from(KEYS), value=VALUES)
def test_every_key_with_any_value_runs_or_is_refused_in_one_line(key, value):
    if "\x00" in value or "\n" in value or "\r" in value:
        value = value.replace("\x00", "").replace("\n", " ").replace("\r", " ")
    tmp = Path(tempfile.mkdtemp(prefix="badinput-"))
    try:
        out = tmp / "run"
        sets = ["sim.time_limit=0.5", "planner.name=keep-lane", "sim.fcd_output=false"]
        sets = [s for s in sets if not s.startswith(f"{key}=")]
        argv = ["run", "--scenario", "coop-sparse", "--out", str(out), "--quiet"]
        for item in [*sets, f"{key}={value}"]:
            argv += ["--set", item]
        code, err = _run(argv)
        assert code in (0, 2), f"{key}={value!r}: exit {code}: {err}"
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("cosim: error: "), (key, value, err)
            assert not out.exists() and not any(tmp.iterdir()), f"{key}={value!r} left files"
        else:
            summary = json.loads((out / "summary.json").read_text())
            assert summary["outcome"] != "error", (key, value, summary.get("detail"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

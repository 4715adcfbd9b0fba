"""Replay a run in sumo-gui (``cosim replay RUN_DIR``).

``cosim run`` writes, beside ``fcd.xml``, the network the run used (``road.net.xml``), the
vehicle types (``vtypes.add.xml``, from the scenario's routes: sizes and colours) and
``replay.sumocfg``: SUMO's ``fcd-replay`` device then moves every vehicle, the ego included,
along its recorded trajectory, so that sumo-gui shows the run as it happened (SUMO's own models
do not drive anything).  ``sumo-gui -c RUN_DIR/replay.sumocfg`` does the same by hand.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import sumo

REPLAY_FILES = ("road.net.xml", "vtypes.add.xml", "replay.sumocfg")


def replay_options(step: float, end: float, begin: float = 0.0) -> dict[str, str]:
    """SUMO's options of a replay [s]: our file names only, no output of any kind."""
    return {
        "net-file": "road.net.xml", "additional-files": "vtypes.add.xml", "begin": f"{begin:g}",
        "end": f"{end:g}", "step-length": f"{step:g}", "device.fcd-replay.file": "fcd.xml",
        "no-step-log": "true",
    }  # fmt: skip


def write_replay_files(
    folder: Path, net_file: Path, route_file: Path, step: float, end: float, begin: float = 0.0
):
    """The network, the vehicle types and the SUMO configuration that replays ``fcd.xml``."""
    shutil.copyfile(net_file, folder / "road.net.xml")
    types = ET.Element("additional")
    for vtype in ET.parse(route_file).getroot().iter("vType"):
        types.append(vtype)
    ET.ElementTree(types).write(folder / "vtypes.add.xml", encoding="unicode")
    config = ET.Element("configuration")  # SUMO reads every element with a value as an option
    for name, value in replay_options(step, end, begin).items():
        ET.SubElement(config, name, value=value)
    ET.indent(config)
    ET.ElementTree(config).write(folder / "replay.sumocfg", encoding="unicode")


def retarget_fcd_header(fcd: Path, staged: Path, final: Path) -> None:
    """Name ``final`` instead of the staging folder ``staged`` in the configuration SUMO wrote
    at the top of ``fcd`` (its ``fcd-output`` path), the rest copied unchanged."""
    head_size = 1 << 16  # SUMO's header comment comes first, a few kB
    tmp = fcd.with_name(fcd.name + ".part")
    with open(fcd, "rb") as src, open(tmp, "wb") as dst:
        head = src.read(head_size)
        end = head.find(b"-->")
        if end >= 0:
            head = head[:end].replace(str(staged).encode(), str(final).encode()) + head[end:]
        dst.write(head)
        shutil.copyfileobj(src, dst)
    tmp.replace(fcd)


def replay(folder: Path, gui: bool = True) -> list[str]:
    """Open run ``folder`` in sumo-gui (``gui`` False: the same replay in headless ``sumo``);
    returns the command.  ``ValueError`` when the folder has no replay files or no display."""
    folder = Path(folder)
    missing = [n for n in (*REPLAY_FILES, "fcd.xml") if not (folder / n).is_file()]
    if missing:
        raise ValueError(
            f"{str(folder)!r} cannot be replayed: no {', '.join(missing)} "
            "(a cosim run folder, with sim.fcd_output on)"
        )
    if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError(
            "no display for sumo-gui; on a machine with one, open "
            f"{str(folder / 'replay.sumocfg')!r} in sumo-gui"
        )
    binary = Path(sumo.SUMO_HOME) / "bin" / ("sumo-gui" if gui else "sumo")
    # from the known file names and the run's own step and length, never from the folder's
    # replay.sumocfg, which could name outputs anywhere
    step, end, begin = _step_and_end(folder)
    cmd = [str(binary), *(f"--{k}={v}" for k, v in replay_options(step, end, begin).items())]
    subprocess.run(cmd, cwd=folder, check=False)
    return cmd


def _step_and_end(folder: Path) -> tuple[float, float]:
    """The run's step length and SUMO's end time [s] (the last state's time plus a step), from
    its ``summary.json``."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
        step = float(summary["config"]["sim"]["step_length"])
        scen = summary["config"]["scenario"]
        # SUMO's clock: the run's times count from scenario.begin, its warm-up before it
        begin = float(scen.get("begin", 0.0))
        start = max(0.0, begin - float(scen.get("warmup", 300.0))) if begin > 0 else 0.0
        end = float(summary["sim_time_s"]) + step + begin
    except (OSError, ValueError, KeyError, TypeError):
        raise ValueError(f"{str(folder)!r} cannot be replayed: no readable summary.json") from None
    if not (0 < step <= 1 and 0 <= start < end < 1e7 + 1e5):
        raise ValueError(f"{str(folder)!r}: summary.json gives step {step} s and end {end} s")
    return step, end, start

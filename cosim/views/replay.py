"""Replay a run in sumo-gui (``cosim replay RUN_DIR``).

``cosim run`` writes, beside ``fcd.xml``, the network the run used (``road.net.xml``), the
vehicle types (``vtypes.add.xml``, from the scenario's routes: sizes and colours) and
``replay.sumocfg``: SUMO's ``fcd-replay`` device then moves every vehicle, the ego included,
along its recorded trajectory, so that sumo-gui shows the run as it happened (SUMO's own models
do not drive anything).  ``sumo-gui -c RUN_DIR/replay.sumocfg`` does the same by hand.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import sumo

REPLAY_FILES = ("road.net.xml", "vtypes.add.xml", "replay.sumocfg")


def write_replay_files(folder: Path, net_file: Path, route_file: Path, step: float, end: float):
    """The network, the vehicle types and the SUMO configuration that replays ``fcd.xml``."""
    shutil.copyfile(net_file, folder / "road.net.xml")
    types = ET.Element("additional")
    for vtype in ET.parse(route_file).getroot().iter("vType"):
        types.append(vtype)
    ET.ElementTree(types).write(folder / "vtypes.add.xml", encoding="unicode")
    config = f"""<configuration>
    <input>
        <net-file value="road.net.xml"/>
        <additional-files value="vtypes.add.xml"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{end:g}"/>
        <step-length value="{step:g}"/>
    </time>
    <device.fcd-replay.file value="fcd.xml"/>
    <report><no-step-log value="true"/></report>
</configuration>
"""
    (folder / "replay.sumocfg").write_text(config)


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
    cmd = [str(binary), "-c", "replay.sumocfg"]
    subprocess.run(cmd, cwd=folder, check=False)
    return cmd

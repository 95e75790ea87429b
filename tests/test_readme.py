"""The README's commands work as they are written: every fenced command that needs no
external program (SITL, a vehicle on a fixed port, pip) is run, each in a fresh folder."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
OURS = ("coopsearch ", "coopsearch-ground ", "fake-autopilot ")
# what a command needs that a test cannot give it, by its words
NEEDS = {"sim_vehicle.py": "ArduPilot SITL", "upload --connect": "a vehicle on a fixed port",
         "download --connect": "a vehicle on a fixed port", "pytest": "the test run itself"}


def commands() -> list[str]:
    """Our commands in the README's plain fenced blocks; a block that starts an external
    program gives its words to every command of it (they need what it starts)."""
    out = []
    for block in re.findall(r"```\n(.*?)```", README.read_text(), flags=re.S):
        needs = " ".join(w for w in NEEDS if w in block and w == "sim_vehicle.py")
        for line in block.splitlines():
            line = line.strip()
            if line.startswith("pip install") and "&&" in line:
                line = line.split("&&", 1)[1].strip()  # the install is the test's own
            if line.startswith(OURS):
                out.append(f"{line}  # {needs}" if needs else line)
    return out


def test_the_readme_shows_commands_to_run():
    assert len(commands()) >= 8 and any(c.startswith("coopsearch demo") for c in commands())


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("command", commands())
def test_a_readme_command_runs_as_written(command, tmp_path):
    missing = [why for word, why in NEEDS.items() if word in command]
    if missing:
        pytest.skip(f"needs {', '.join(missing)}")
    r = subprocess.run(["bash", "-c", command], cwd=tmp_path, capture_output=True,
                       text=True, timeout=280)
    assert r.returncode == 0, f"{command}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert any(tmp_path.iterdir()), "the command wrote nothing"

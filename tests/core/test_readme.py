"""The README's examples run verbatim on the bundled data.

The Python block under "Plan a shot in Python" is executed as it stands; every ``studykit``
line of the shell block under "The command line" is run, in order, in a scratch folder that
sees the repository's ``data/`` (the commands' relative paths), and must exit 0 without a
traceback. A line marked ``# runs until stopped`` (a server, the simulated vehicle) is started
and must still be running after a few seconds, then it is stopped.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
LONG_RUNNING = "# runs until stopped"


def _block(heading: str, lang: str) -> str:
    section = README.split(f"## {heading}", 1)[1].split("\n## ", 1)[0]
    match = re.search(rf"```{lang}\n(.*?)```", section, re.S)
    assert match, f"README section {heading!r} has no ```{lang} block"
    return match.group(1)


def _commands() -> list[str]:
    lines = [line.strip() for line in _block("The command line", "sh").splitlines()]
    return [line for line in lines if line.startswith("studykit ")]


def test_the_python_example_runs():
    code = _block("Plan a shot in Python", "python")
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["traj"].end_time > 0


@pytest.mark.slow
def test_the_command_line_examples_run_verbatim(tmp_path):
    (tmp_path / "data").symlink_to(ROOT / "data")
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    commands = _commands()
    assert len(commands) >= 6
    for line in commands:
        args = line.split("#", 1)[0].split()
        cmd = [sys.executable, "-m", "studykit.cli", *args[1:]]
        if LONG_RUNNING in line:
            proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            time.sleep(6)
            alive = proc.poll() is None
            proc.send_signal(signal.SIGINT)
            try:
                _, err = proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
            assert alive, f"{line!r} stopped early: {err[-2000:]}"
            assert "Traceback" not in err, f"{line!r}: {err[-2000:]}"
            continue
        out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert out.returncode == 0, f"{line!r} exited {out.returncode}:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
        assert "Traceback" not in out.stderr, f"{line!r}: {out.stderr[-3000:]}"

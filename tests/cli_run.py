"""Running the ``cursorial`` command line from a test, as a user would: a subprocess of this Python."""

from __future__ import annotations

import os
import subprocess
import sys

ENV = {**os.environ, "MUJOCO_GL": "egl"}


def cursorial(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """``cursorial ARGS...`` in a subprocess; its exit code, stdout and stderr."""
    return subprocess.run(
        [sys.executable, "-m", "cursorial.cli", *args], capture_output=True, text=True, env=ENV, timeout=timeout
    )


def assert_one_line_error(proc: subprocess.CompletedProcess, *words: str) -> None:
    """The command exited 2 with one line ``cursorial: error: ...`` containing ``words``, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("cursorial: error:"), lines[0]
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], lines[0]

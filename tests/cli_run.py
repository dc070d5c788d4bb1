"""The real `drumc` command line, run in a subprocess as a user runs it (one home for
every CLI test: exit code, stdout and stderr of a fresh interpreter)."""

from __future__ import annotations

import subprocess
import sys


def drumc(*args, cwd=None, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "drumc.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        **kwargs,
    )

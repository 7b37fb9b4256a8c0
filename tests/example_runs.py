"""Runs an example script as a user would, and reads the summary lines the examples print."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOUND_LINE = re.compile(r"lower bound: (\w+), finite bounds (\d+)/(\d+) \(max ([-\d.inf]+)\), targets raised ([\d.]+)%")
FINAL_LINE = re.compile(r"final eval return: ([\d.]+)")


def run_example(script: str, *args: str) -> list[str]:
    """The stdout lines of ``python examples/<script> <args>``, one thread, from the repository root."""
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "RL_WARNINGS": "False",
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    proc = subprocess.run(
        [sys.executable, f"examples/{script}", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout.strip().splitlines()


def bound_summary(line: str) -> tuple[str, int, int, float, float]:
    """(estimator class, finite bounds, stored rows, max bound, % of targets raised) of a 'lower bound:' line."""
    match = BOUND_LINE.fullmatch(line)
    assert match, line
    estimator, finite, stored, max_bound, raised = match.groups()
    return estimator, int(finite), int(stored), float(max_bound), float(raised)

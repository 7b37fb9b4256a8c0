"""examples/two_lines.py runs on a tiny budget, and its two lines really bound the DQN targets."""
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GAMMA = 0.99


def test_two_lines_example_runs_and_bounds_targets():
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RL_WARNINGS": "False",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    # 750 frames (3 batches of 250), the first batch random: 2 x 125 updates.
    proc = subprocess.run([sys.executable, "examples/two_lines.py", "--frames", "750", "--random-frames", "250",
                           "--seed", "0"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr

    lines = proc.stdout.strip().splitlines()
    bound = re.fullmatch(r"lower bound: (\w+), finite bounds (\d+)/(\d+) \(max ([-\d.inf]+)\), "
                         r"targets raised ([\d.]+)%", lines[-2])
    assert bound, proc.stdout
    estimator, finite, stored, max_bound, raised = bound.groups()
    # Without line 2 the loss keeps TorchRL's TD0Estimator; without line 1 the buffer stores no bound at all.
    assert estimator == "LowerBoundedTDEstimator"
    assert int(stored) == 750
    # CartPole episodes of random and early policies terminate within a few dozen steps: most rows are bounded,
    # with the return-to-go of a reward-1 task, at least 1 and below 1 / (1 - gamma).
    assert int(finite) > int(stored) // 2
    assert 1.0 <= float(max_bound) < 1.0 / (1.0 - GAMMA)
    # An untrained Q' is near 0, so the bound lifts a good share of the targets r + gamma * Q'(s', a').
    assert float(raised) > 0.0

    final = re.fullmatch(r"final eval return: ([\d.]+)", lines[-1])
    assert final, proc.stdout
    assert 1.0 <= float(final.group(1)) <= 500.0  # a CartPole-v1 episode lasts 1 to 500 steps

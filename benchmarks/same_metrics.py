"""Fixed-seed trainer runs whose logged metrics must not change across a refactoring.

Runs ``env=cartpole method=lb_dr`` (DQN) and ``experiment=fetch_ddpg_cpu env=fetch_push method=lb_dr_gd``
(DDPG + HER + both bounds), each with checkpoints (so episodes are cut and the buffer saved) and the single
in-process collector (two worker processes did not give repeatable logs then; they do since the hindsight
buffer's arrival-order fix and the collectors' arrival-order ids, BENCHMARKS.md), and records every logged
series except wall-clock rates.

    python benchmarks/same_metrics.py record before.json      # on the old commit
    python benchmarks/same_metrics.py record after.json       # on the new one
    python benchmarks/same_metrics.py record after_nearest.json --round-to-nearest
    python benchmarks/same_metrics.py compare before.json after.json

``--round-to-nearest`` narrows the float64 bounds to float32 by rounding to nearest, as before issue 13, instead
of toward -inf, to tell that deliberate change apart from everything else.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from record_runs import FETCH_CPU_AS_RECORDED  # (benchmarks/, the script's own directory)

ROOT = Path(__file__).resolve().parents[1]
RUNS = {
    "cartpole_lb_dr": [
        "env=cartpole",
        "algo=dqn",
        "method=lb_dr",
        "total_frames=3000",
        "checkpoint.every_frames=1000",
        "eval.every_frames=1000",
        "eval.episodes=2",
        "progress_bar=false",
        "seed=3",
    ],
    "fetch_push_lb_dr_gd": [
        "experiment=fetch_ddpg_cpu",
        *FETCH_CPU_AS_RECORDED,
        "env=fetch_push",
        "method=lb_dr_gd",
        "total_frames=1500",
        "checkpoint.every_frames=500",
        "eval.every_frames=500",
        "eval.episodes=2",
        "progress_bar=false",
        "seed=3",
        "collector=single",
    ],
}


def record(out: Path, round_to_nearest: bool) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from trainer_configs import config, train

    if round_to_nearest:
        import numpy as np

        import torchrl_lb.data.writers as writers

        writers.narrow_down = lambda values: values.astype(np.float32)
    logged = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in RUNS.items():
            run_dir = Path(tmp) / name
            train(config(*overrides), run_dir=run_dir)
            scalars = run_dir / "logs" / "scalars"
            logged[name] = {
                str(p.relative_to(scalars)): p.read_text()
                for p in sorted(scalars.rglob("*.csv"))
                if not str(p.relative_to(scalars)).startswith("perf")
            }
    out.write_text(json.dumps(logged, indent=1, sort_keys=True))


def compare(first: Path, second: Path) -> bool:
    a, b = json.loads(first.read_text()), json.loads(second.read_text())
    same = True
    for name in RUNS:
        rows = sum(v.count("\n") for v in a[name].values())
        differing, largest = 0, 0.0
        for series, text in a[name].items():
            for x, y in zip(text.splitlines(), b[name].get(series, "").splitlines()):
                if x != y:
                    differing += 1
                    fx, fy = float(x.split(",")[1]), float(y.split(",")[1])
                    largest = max(largest, abs(fx - fy) / max(abs(fx), 1e-12))
        identical = a[name] == b[name]
        same &= identical
        print(
            f"{name}: {len(a[name])} series, {rows} values: "
            + ("identical" if identical else f"{differing} values differ, largest relative difference {largest:.1e}")
        )
    return same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out", type=Path)
    rec.add_argument("--round-to-nearest", action="store_true")
    cmp = sub.add_parser("compare")
    cmp.add_argument("first", type=Path)
    cmp.add_argument("second", type=Path)
    args = parser.parse_args()
    if args.command == "record":
        record(args.out, args.round_to_nearest)
    else:
        sys.exit(0 if compare(args.first, args.second) else 1)


if __name__ == "__main__":
    main()

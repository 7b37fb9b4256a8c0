"""The same-logs fixtures: fixed-seed trainer runs and every bundle's composed settings, which must not change
unless a change means them to.

    python benchmarks/record_runs.py        # or: make fixtures

writes ``tests/data/fixed_seed_logs.json`` (every logged series but wall-clock rates of each case in ``CASES``,
run through ``sota-implementations/train.py`` on the command line, so the record does not depend on the
trainer's internals) and ``tests/data/composed_configs.json`` (the default config and each ``experiment=`` bundle,
resolved). ``tests/test_same_logs.py`` runs and composes the same and compares exactly. A change that alters a
run or a bundle on purpose re-records them, and its diff of ``tests/data/`` is reviewed with the change: the
fixtures' history is git's, not a table in the test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOGS_FIXTURE = ROOT / "tests" / "data" / "fixed_seed_logs.json"
CONFIGS_FIXTURE = ROOT / "tests" / "data" / "composed_configs.json"

#: A few hundred frames each: collect, store, update and evaluate a few times.
SHORT = [
    "total_frames=600",
    "algo.frames_per_batch=100",
    "algo.init_random_frames=200",
    "algo.updates_per_batch=3",
    "algo.batch_size=32",
    "eval.every_frames=300",
    "eval.episodes=1",
    "eval.max_steps=60",
    "progress_bar=false",
    "num_threads=1",
    "seed=5",
]

#: fetch_ddpg_cpu as it was when the Fetch cases were recorded (issue 15 moved it to a 1M buffer, Adam eps 1e-7 and
#: 40 updates per batch, which SHORT overrides anyway).
FETCH_CPU_AS_RECORDED = ["algo.buffer_size=200000", "algo.adam_eps=1e-8", "algo.updates_per_batch=10"]

#: name -> overrides: the baseline, both bounds, the related methods, a checkpointed run, each algorithm family.
CASES: dict[str, list[str]] = {
    "dqn_none": ["env=cartpole", "algo=dqn", "method=none"],
    "dqn_lb_dr_checkpointed": ["env=cartpole", "algo=dqn", "method=lb_dr", "checkpoint.every_frames=300"],
    "dqn_lb_dr_checkpointed_resetting": [
        "env=cartpole",
        "algo=dqn",
        "method=lb_dr",
        "checkpoint.every_frames=300",
        "checkpoint.reset_envs=true",
    ],
    "dqn_nstep_lb_dr": ["env=cartpole", "algo=dqn", "method=nstep_lb_dr"],
    "dqn_td_lambda": ["env=cartpole", "algo=dqn", "method=td_lambda"],
    "dqn_retrace": ["env=cartpole", "algo=dqn", "method=retrace"],
    "dqn_opt_tight": ["env=cartpole", "algo=dqn", "method=opt_tight"],
    "dqn_q_lb": ["env=cartpole", "algo=dqn", "method=q_lb"],
    "discrete_sac_lb_dr": ["env=cartpole", "algo=discrete_sac", "method=lb_dr"],
    "sac_retrace": ["env=pendulum", "algo=sac", "method=retrace"],
    "td3_lb_dr": ["env=pendulum", "algo=td3", "method=lb_dr"],
    "ddpg_her_fetch_reach": [
        "experiment=fetch_ddpg_cpu",
        *FETCH_CPU_AS_RECORDED,
        "env=fetch_reach",
        "method=her",
        "collector=single",
    ],
    "ddpg_lb_dr_gd_fetch_push": [
        "experiment=fetch_ddpg_cpu",
        *FETCH_CPU_AS_RECORDED,
        "env=fetch_push",
        "method=lb_dr_gd",
        "collector=single",
    ],
}


def logged_series(run_dir: Path) -> dict[str, str]:
    """Every CSV series the run logged, by path under ``logs/scalars``, but the wall-clock rates (``perf/``)."""
    scalars = run_dir / "logs" / "scalars"
    series = {str(p.relative_to(scalars)): p.read_text() for p in sorted(scalars.rglob("*.csv"))}
    return {name: text for name, text in series.items() if not name.startswith("perf")}


def run_case(name: str, out_dir: Path) -> dict[str, str]:
    """Runs case ``name`` through the command line into ``out_dir``; returns its logged series."""
    command = [
        sys.executable,
        str(ROOT / "sota-implementations" / "train.py"),
        *CASES[name],
        *SHORT,
        f"hydra.run.dir={out_dir}",
    ]
    # PyTorch's AVX2 kernels, as tests/conftest.py pins them: its AVX-512 kernels round some ops differently
    env = {**os.environ, "ATEN_CPU_CAPABILITY": os.environ.get("ATEN_CPU_CAPABILITY", "avx2")}
    subprocess.run(command, check=True, cwd=ROOT, capture_output=True, env=env)
    return logged_series(out_dir)


def bundles() -> list[str]:
    """``"<defaults>"`` (the config without ``experiment=``) and every bundle of ``configs/experiment/``."""
    return ["<defaults>", *sorted(path.stem for path in (ROOT / "configs" / "experiment").glob("*.yaml"))]


def composed_config(bundle: str) -> dict:
    """The settings ``bundle`` composes to, resolved, as a plain dict (``run_dir``, Hydra's output directory,
    which has no value outside a Hydra run, set to ``"."``)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf, open_dict

    from torchrl_lb.trainer.registry import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[] if bundle == "<defaults>" else [f"experiment={bundle}"])
    with open_dict(cfg):
        cfg.run_dir = "."
    return OmegaConf.to_container(cfg, resolve=True)


def _write(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


def main() -> None:
    _write(CONFIGS_FIXTURE, {bundle: composed_config(bundle) for bundle in bundles()})
    with tempfile.TemporaryDirectory() as tmp:
        _write(LOGS_FIXTURE, {name: run_case(name, Path(tmp) / name) for name in CASES})


if __name__ == "__main__":
    main()

"""The trainer's refactoring into a readable script (issue 17) changed no behaviour: fixed-seed runs log exactly
what they logged before it, and every shipped bundle composes to the settings it had.

The records were made on the commit before the change (f14a9e4) with ``benchmarks/record_runs.py`` (through
the command line) and ``OmegaConf.to_container`` of each composed bundle.
"""
import json
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from trainer_configs import ROOT, config, parse_series, run_logs, train

sys.path.insert(0, str(ROOT / "benchmarks"))
from record_runs import CASES, SHORT  # noqa: E402

DATA = Path(__file__).parent / "data"
LOGS = json.loads((DATA / "fixed_seed_logs_f14a9e4.json").read_text())
CONFIGS = json.loads((DATA / "composed_configs_f14a9e4.json").read_text())

#: What the schema changed on purpose: atari_dqn_paper inherited atari_sac_paper's discrete-SAC settings, which
#: the DQN schema refuses. Two did nothing (tau, target_entropy_spread); target_update_every=20 made the DQN's
#: hard target copies 20 times rarer than its target_update_interval says (every 40000 updates, not 2000).
DROPPED = {"atari_dqn_paper": {"algo.tau": 0.05, "algo.target_entropy_spread": 0.1}}
#: mountaincar_continuous_td3 became a parity bundle (issue 14): the RL Zoo's Ornstein-Uhlenbeck noise (sigma 0.5,
#: a new key), 100k frames, no checkpoint (it would cut episodes), 10 evaluation episodes every 10k frames.
CHANGED = {"atari_dqn_paper": {"algo.target_update_every": (20, 1)},
           "mountaincar_continuous_td3": {"total_frames": (40000, 100000), "checkpoint.every_frames": (10000, 0),
                                          "eval.episodes": (5, 10), "eval.every_frames": (5000, 10000),
                                          "algo.sigma_init": (1.0, 0.5), "algo.sigma_end": (0.3, 0.5)}}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fixed_seed_logs_are_unchanged(case, tmp_path):
    train(config(*CASES[case], *SHORT), run_dir=tmp_path)
    assert run_logs(tmp_path) == {name.removesuffix(".csv"): parse_series(text) for name, text in LOGS[case].items()}


def _flatten(tree, prefix=""):
    if isinstance(tree, dict) and tree:
        return {k: v for key, value in tree.items() for k, v in _flatten(value, f"{prefix}{key}.").items()}
    return {prefix[:-1]: tree}


@pytest.mark.parametrize("bundle", sorted(CONFIGS))
def test_bundles_compose_to_the_settings_they_had(bundle):
    cfg = config() if bundle == "<defaults>" else config(f"experiment={bundle}")
    cfg.run_dir = "."  # Hydra's output directory, outside a Hydra run
    now, before = _flatten(OmegaConf.to_container(cfg, resolve=True)), _flatten(CONFIGS[bundle])
    dropped = DROPPED.get(bundle, {})
    assert {key: before[key] for key in dropped} == dropped and not set(dropped) & set(now)
    changed = {key: (value, now.get(key, "<absent>")) for key, value in before.items()
               if key not in dropped and now.get(key, "<absent>") != value}
    assert changed == CHANGED.get(bundle, {})

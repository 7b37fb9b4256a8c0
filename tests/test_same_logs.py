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
                                          "algo.sigma_init": (1.0, 0.5), "algo.sigma_end": (0.3, 0.5)},
           # issue 15: the HER reference's replay ratio on one worker (40 updates per 100 frames), a 1M buffer,
           # Adam eps 1e-7, and a FetchPush-sized budget and evaluation
           "fetch_ddpg_cpu": {"total_frames": (20000, 600000), "eval.every_frames": (2000, 25000),
                              "eval.episodes": (20, 50), "checkpoint.every_frames": (10000, 50000),
                              "algo.buffer_size": (200000, 1000000), "algo.adam_eps": (1e-08, 1e-07),
                              "algo.updates_per_batch": (10, 40)},
           # issue 15: Pioneer's CPU bundle at fetch_ddpg_cpu's replay ratio, the settings with which TD3 + HER learned
           # Push (docs/results.md). (Both Pioneer bundles now also set algo.loss_function: l2, the paper's Eq. 3, a
           # key the record predates.)
           "pioneer_td3_cpu": {"total_frames": (100000, 600000),
                               "eval.every_frames": (5000, 25000), "eval.episodes": (20, 50),
                               "checkpoint.every_frames": (50000, 100000), "algo.buffer_size": (300000, 1000000),
                               "algo.adam_eps": (1e-08, 1e-07), "algo.updates_per_batch": (20, 40)}}


#: Cases that changed on purpose by float rounding only, with the relative tolerance their values now keep: issue 15
#: made HER's action penalty reuse the actor loss's actions (no second actor pass), so the two terms' gradients
#: meet before the actor and round differently (measured: at most 2.1e-7 relative over these runs).
ROUNDING = {"ddpg_her_fetch_reach": 1e-5, "ddpg_lb_dr_gd_fetch_push": 1e-5}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fixed_seed_logs_are_unchanged(case, tmp_path):
    train(config(*CASES[case], *SHORT), run_dir=tmp_path)
    now = run_logs(tmp_path)
    recorded = {name.removesuffix(".csv"): parse_series(text) for name, text in LOGS[case].items()}
    if case not in ROUNDING:
        assert now == recorded
        return
    assert now.keys() == recorded.keys()
    for name, series in recorded.items():
        assert [step for step, _ in now[name]] == [step for step, _ in series], name
        assert [value for _, value in now[name]] == pytest.approx([value for _, value in series], rel=ROUNDING[case]), name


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

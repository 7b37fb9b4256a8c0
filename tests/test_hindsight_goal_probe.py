"""docs/results/fetch_push_cpu/probes/hindsight_goal_probe.py: its per-row share of relabelled draws already met, against a loop over every
draw of two short stored episodes (one whose goal moves, one that stays put), with a distance threshold; and its
per-window tables, worked out by hand, with a storage whose episodes do not pair up refused."""

from __future__ import annotations

import sys

import pytest
import torch
from tensordict import TensorDict

from trainer_configs import ROOT

sys.path.insert(0, str(ROOT / "docs/results/fetch_push_cpu/probes"))
import hindsight_goal_probe  # noqa: E402


def threshold_reward(achieved: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    return -((achieved - goal).norm(dim=-1) > 0.05).float()


def test_met_share_matches_a_loop_over_every_draw():
    # episode 1: four steps, the goal moves at step 2; episode 2: three steps, still
    next_achieved = torch.tensor([[0.0], [0.01], [0.5], [0.52], [1.0], [1.0], [1.0]])
    steps_left = torch.tensor([4, 3, 2, 1, 3, 2, 1])
    expected = []
    for row in range(7):
        met = [
            float(threshold_reward(next_achieved[row], next_achieved[row + d - 1])) == 0.0
            for d in range(1, int(steps_left[row]) + 1)
        ]
        expected.append(sum(met) / len(met))
    shares = hindsight_goal_probe.met_share(next_achieved, steps_left, threshold_reward, chunk=3)
    assert torch.allclose(shares, torch.tensor(expected))
    assert torch.allclose(shares, torch.tensor([0.5, 1 / 3, 1.0, 1.0, 1.0, 1.0, 1.0]))


def stored_episodes() -> TensorDict:
    """Two whole episodes as the hindsight buffer stores them: four steps whose goal moves, three that stay put."""
    achieved = torch.tensor([[0.0], [0.0], [0.01], [0.5], [1.0], [1.0], [1.0]])
    next_achieved = torch.tensor([[0.0], [0.01], [0.5], [0.52], [1.0], [1.0], [1.0]])
    return TensorDict(
        {
            "achieved_goal": achieved,
            "next": {"achieved_goal": next_achieved},
            "_hindsight": {
                "step": torch.tensor([0, 1, 2, 3, 0, 1, 2]),
                "steps_left": torch.tensor([4, 3, 2, 1, 3, 2, 1]),
            },
        },
        batch_size=[7],
    )


def test_window_stats_per_window_so_far_and_still_episodes():
    stats = hindsight_goal_probe.window_stats(stored_episodes(), threshold_reward, window=4, still=0.01)
    first_episode = (0.5 + 1 / 3 + 1.0 + 1.0) / 4
    assert stats["met"] == pytest.approx([first_episode, 1.0])
    assert stats["met_so_far"] == pytest.approx([first_episode, (0.5 + 1 / 3 + 5.0) / 7])
    assert stats["still"] == [0.0, 1.0]  # the first goal ended 0.52 from its start, the second where it began


def test_window_stats_refuses_episodes_that_do_not_pair_up():
    with pytest.raises(ValueError, match="do not pair up"):
        hindsight_goal_probe.window_stats(stored_episodes()[1:], threshold_reward, window=4, still=0.01)

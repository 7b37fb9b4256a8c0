"""Offline lb-DR: the return-to-go of a fixed dataset is computed once, as it is written, and bounds an offline
loss's (discrete CQL's) TD target; examples/offline_cql.py runs on a tiny budget."""

import math

import torch
from example_runs import FINAL_LINE, bound_summary, run_example
from loss_checks import capture_targets
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import GymEnv, InitTracker, TransformedEnv
from torchrl.envs.utils import RandomPolicy
from torchrl.modules import MLP, QValueActor
from torchrl.objectives import DiscreteCQLLoss

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, LowerBoundedTDEstimator, lower_bound

GAMMA = 0.99


def reference_return_to_go(reward: list[float], terminated: list[bool], done: list[bool]) -> list[float]:
    """Plain loops over one env's rows in time order: the discounted return-to-go of each row of a terminated
    episode, -inf in an episode that was truncated or is still open at the end of the dataset."""
    bounds, episode = [], []
    for r, term, end in zip(reward, terminated, done):
        episode.append(r)
        if end:
            ret, tail = 0.0, []
            for x in reversed(episode):
                ret = x + GAMMA * ret
                tail.append(ret)
            bounds += list(reversed(tail)) if term else [-math.inf] * len(episode)
            episode = []
    return bounds + [-math.inf] * len(episode)


def test_dataset_bounds_are_written_once_and_bound_the_offline_target():
    torch.manual_seed(0)
    env = TransformedEnv(GymEnv("CartPole-v1"), InitTracker())
    env.set_seed(0)
    collector = Collector(env, RandomPolicy(env.action_spec), frames_per_batch=600, total_frames=600)
    dataset = next(iter(collector)).reshape(-1)
    collector.shutdown()
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(600), batch_size=600)
    DiscountedReturnToGo(gamma=GAMMA).attach(rb)
    rb.extend(dataset)

    stored = rb.storage.get(slice(0, 600))
    expected = reference_return_to_go(
        dataset["next", "reward"].view(-1).tolist(),
        dataset["next", "terminated"].view(-1).tolist(),
        dataset["next", "done"].view(-1).tolist(),
    )
    bound = stored[LOWER_BOUND_KEY].view(-1)
    assert torch.isinf(torch.tensor(expected)).sum() < 600 // 2  # random CartPole episodes: most terminate
    torch.testing.assert_close(bound, torch.tensor(expected, dtype=bound.dtype))

    actor = QValueActor(
        MLP(in_features=4, out_features=2, num_cells=[32]), in_keys=["observation"], spec=env.action_spec
    )
    loss = DiscreteCQLLoss(actor, action_space=env.action_spec, delay_value=True)
    loss.make_value_estimator(gamma=GAMMA)
    lower_bound(loss, rb)
    assert isinstance(loss.value_estimator, LowerBoundedTDEstimator)
    targets = capture_targets(loss)
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    for _ in range(3):  # offline updates: nothing is written, the bounds stay what the write made them
        batch = rb.sample()
        out = loss(batch)
        optim.zero_grad()
        (out["loss_qvalue"] + out["loss_cql"]).backward()
        optim.step()
        finite = batch[LOWER_BOUND_KEY].view(-1).isfinite()
        assert (targets[-1].view(-1)[finite] >= batch[LOWER_BOUND_KEY].view(-1)[finite]).all()
        assert float(loss.value_estimator.diagnostics["frac_bound_higher"]) > 0  # an untrained Q' is near 0
    assert torch.equal(rb.storage.get(slice(0, 600))[LOWER_BOUND_KEY].view(-1), bound)


def test_offline_example_runs_and_bounds_targets():
    lines = run_example("offline_cql.py", "--dataset-frames", "1000", "--updates", "50", "--seed", "0")
    estimator, finite, stored, max_bound, raised = bound_summary(lines[-2])
    assert estimator == "LowerBoundedTDEstimator" and stored == 1000
    assert 0 < finite < 1000  # the episode cut by the end of the dataset has no bound
    assert 1.0 <= max_bound < 1.0 / (1.0 - GAMMA) and raised > 0.0
    assert FINAL_LINE.fullmatch(lines[-1]), lines

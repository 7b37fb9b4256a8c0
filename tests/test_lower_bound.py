"""lower_bound(loss, ...): what it accepts, what it refuses, the gamma check against the buffer, and the bound's
way into the losses that select keys before their target."""

import gc
import math
import warnings
import weakref

import pytest
import torch
from loss_checks import BATCH, build_pair, capture_targets, run
from loss_factories import BOUND_UNDER_NEXT, GAMMA, LOSS_FACTORIES, make_batch, make_ddpg, make_dqn, make_redq, make_sac
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, MultiStepTransform
from torchrl.objectives import A2CLoss, ClipPPOLoss, SACLoss, ValueEstimators
from torchrl.objectives.tqc import TQCLoss

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, LowerBoundedTDEstimator, lower_bound
from torchrl_lb._keys import BOUND_KIND_KEY, BOUND_KIND_RETURN
from torchrl_lb.objectives import SELECTING_LOSSES, SUPPORTED_LOSSES, install_estimator


def test_returns_loss_and_is_idempotent():
    loss = make_dqn()
    loss.make_value_estimator(gamma=GAMMA)
    assert lower_bound(loss, alpha=0.5) is loss
    lower_bound(loss, alpha=0.7)
    assert isinstance(loss.value_estimator, LowerBoundedTDEstimator)
    assert loss.value_estimator.alpha == 0.7


def test_gamma_checked_against_replay_buffer_and_transforms():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    good = DiscountedReturnToGo(GAMMA).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    lower_bound(loss, good)
    bad = DiscountedReturnToGo(0.99).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    with pytest.raises(ValueError, match="gamma=0.99"):
        lower_bound(loss, bad)
    not_attached = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(GAMMA))
    with pytest.raises(RuntimeError, match=r"\.attach\(rb\)"):
        lower_bound(loss, not_attached)
    with pytest.raises(ValueError, match="MultiStepTransform"):
        lower_bound(loss, Compose(DiscountedReturnToGo(GAMMA), MultiStepTransform(3, 0.5)))
    with pytest.raises(TypeError, match="bounds must be"):
        lower_bound(loss, "not a buffer")


def test_alpha_checked():
    loss = make_sac()
    loss.make_value_estimator(gamma=GAMMA)
    with pytest.raises(ValueError, match="alpha"):
        lower_bound(loss, alpha=2.0)


@pytest.mark.parametrize("loss_class", [ClipPPOLoss, A2CLoss])
def test_unsupported_losses_raise_type_error_naming_the_supported_ones(loss_class):
    with pytest.raises(TypeError, match=loss_class.__name__) as error:
        lower_bound(loss_class.__new__(loss_class))  # refused on its class, before anything is read
    message = str(error.value)
    assert "not known to be a TD(0) target" in message
    assert all(cls.__name__ in message for cls in SUPPORTED_LOSSES)


def test_tqc_is_refused_with_the_reason():
    tqc = TQCLoss.__new__(TQCLoss)  # a SACLoss subclass with its own quantile target
    with pytest.raises(TypeError, match="does not apply to TQCLoss") as error:
        lower_bound(tqc)
    message = str(error.value)
    for reason in ("quantile atoms", "not a lower bound of each quantile", "bias the mean upward"):
        assert reason in message


def test_subclasses_of_supported_losses_are_refused():
    class MySAC(SACLoss):
        pass

    loss = MySAC.__new__(MySAC)
    with pytest.raises(TypeError, match="not their subclasses: MySAC subclasses SACLoss"):
        lower_bound(loss)


def test_selecting_losses_are_the_ones_that_drop_a_root_bound():
    """Installed without lower_bound's copy under "next", the estimator of exactly these losses finds no bound in a
    batch that carries one at the root: the reason for the copy (and a canary for a TorchRL that stops selecting)."""
    dropping = set()
    for name, factory in LOSS_FACTORIES.items():
        torch.manual_seed(0)
        loss = factory()
        loss.make_value_estimator(gamma=GAMMA)
        install_estimator(loss, LowerBoundedTDEstimator)
        batch = make_batch(name, BATCH, terminated=False)
        batch.set(LOWER_BOUND_KEY, torch.zeros(BATCH, 1))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run(loss, batch)
        if any("not bounded" in str(w.message) for w in caught):
            dropping.add(name)
    assert dropping == BOUND_UNDER_NEXT
    assert {type(LOSS_FACTORIES[name]()) for name in dropping} == set(SELECTING_LOSSES)


@pytest.mark.parametrize("name", sorted(BOUND_UNDER_NEXT))
def test_bound_copied_under_next_in_the_batch_the_loss_writes_priorities_into(name):
    _, loss = build_pair(name)
    batch = make_batch(name, BATCH, terminated=False)
    bound = torch.randn(BATCH, 1)
    batch.set(LOWER_BOUND_KEY, bound)
    batch.set(BOUND_KIND_KEY, torch.full((BATCH, 1), BOUND_KIND_RETURN, dtype=torch.int8))
    loss(batch)
    assert torch.equal(batch["next", LOWER_BOUND_KEY], bound)
    assert torch.equal(batch[LOWER_BOUND_KEY], bound)
    assert "td_error" in batch.keys()
    diagnostics = loss.value_estimator.diagnostics
    assert float(diagnostics["frac_return_bound_higher"]) == float(diagnostics["frac_bound_higher"])


@pytest.mark.parametrize("name", sorted(BOUND_UNDER_NEXT))
def test_sub_loss_called_directly_finds_no_bound(name):
    """The copy runs when the loss is called; a sub-loss called directly does not get it: an error, not silence."""
    loss = LOSS_FACTORIES[name]()
    loss.make_value_estimator(gamma=GAMMA)
    rb = DiscountedReturnToGo(GAMMA).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    lower_bound(loss, rb)
    batch = make_batch(name, BATCH, terminated=False)
    batch.set(LOWER_BOUND_KEY, torch.zeros(BATCH, 1))
    assert float(loss(batch.clone())["loss_qvalue"]) >= 0  # the whole loss: the hook copies the bound
    assert float(loss.value_estimator.diagnostics["frac_bounded"]) == 1.0
    if name == "redq":  # REDQ has no sub-losses
        return
    with pytest.raises(KeyError, match="sub-loss was called directly"):
        loss.qvalue_loss(batch.clone())


def test_bound_already_under_next_is_read_as_it_is():
    loss = make_redq()
    loss.make_value_estimator(gamma=GAMMA)
    lower_bound(loss, bound_key=("next", "f"))
    assert loss.value_estimator.tensor_keys.lower_bound == ("next", "f")
    batch = make_batch("redq", BATCH, terminated=True)
    batch.set(("next", "f"), batch["next", "reward"] + 1.0)
    seen = capture_targets(loss)
    run(loss, batch)
    torch.testing.assert_close(seen[-1], batch["next", "reward"] + 1.0)


def test_reinstalling_on_a_selecting_loss_leaves_one_live_copy():
    """A second lower_bound (or make_value_estimator) replaces the estimator: the earlier copy hook goes inert."""
    loss = make_redq()
    loss.make_value_estimator(gamma=GAMMA)
    lower_bound(loss, alpha=0.5)
    first = weakref.ref(loss.value_estimator)
    lower_bound(loss, alpha=1.0)
    gc.collect()
    assert first() is None  # the first install's copy hook (which held its estimator) was removed, not left
    batch = make_batch("redq", BATCH, terminated=True)
    batch.set(LOWER_BOUND_KEY, batch["next", "reward"] + 1.0)
    seen = capture_targets(loss)
    run(loss, batch)
    torch.testing.assert_close(seen[-1], batch["next", "reward"] + 1.0)
    loss.make_value_estimator(gamma=GAMMA)  # stock TD(0) again: the bound is ignored, and not copied either
    seen = capture_targets(loss)
    mine = batch.clone()
    loss(mine)
    torch.testing.assert_close(seen[-1], batch["next", "reward"])
    assert ("next", LOWER_BOUND_KEY) not in mine.keys(True)


@pytest.mark.parametrize("name", sorted(BOUND_UNDER_NEXT))
def test_selecting_losses_refuse_multi_step_buffers(name):
    """They drop steps_to_next_obs too: an n-step batch would be discounted by gamma, not gamma ** n."""
    loss = LOSS_FACTORIES[name]()
    loss.make_value_estimator(gamma=GAMMA)
    with pytest.raises(ValueError, match="steps_to_next_obs"):
        lower_bound(loss, Compose(DiscountedReturnToGo(GAMMA), MultiStepTransform(3, GAMMA)))
    batch = make_batch(name, BATCH, terminated=False)
    batch.set("steps_to_next_obs", torch.full((BATCH, 1), 3))
    stock = capture_targets(loss)
    run(loss, batch)
    one_step = make_batch(name, BATCH, terminated=False)
    run(loss, one_step)
    assert torch.equal(stock[0], stock[1])  # the stock loss ignores steps_to_next_obs


def test_root_bound_with_minus_inf_still_equals_stock_for_selecting_losses():
    stock, bounded = build_pair("redq")
    batch = make_batch("redq", BATCH, terminated=False)
    batch.set(LOWER_BOUND_KEY, torch.full((BATCH, 1), -math.inf))
    assert torch.equal(run(stock, batch)[0]["loss_qvalue"], run(bounded, batch)[0]["loss_qvalue"])


def test_non_td0_estimator_raises_type_error():
    loss = make_ddpg()
    loss.make_value_estimator(ValueEstimators.TD1, gamma=GAMMA)
    with pytest.raises(TypeError, match="TD\\(0\\)"):
        lower_bound(loss)


def test_bound_key_follows_the_buffer_and_mismatch_raises():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    rb = DiscountedReturnToGo(GAMMA, bound_key="f").attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    lower_bound(loss, rb)
    assert loss.value_estimator.tensor_keys.lower_bound == "f"
    with pytest.raises(ValueError, match="never see a bound"):
        lower_bound(loss, rb, bound_key="lower_bound")


def test_hindsight_buffer_discount_and_key_are_checked():
    from torchrl.data import LazyTensorStorage

    from torchrl_lb.data import HindsightReplayBuffer

    def reward_fn(achieved, desired):
        return -((achieved - desired).norm(dim=-1) > 0.05).float()

    rb = HindsightReplayBuffer(reward_fn, 0.98, goal_bound=True, storage=LazyTensorStorage(10))
    loss = make_dqn()
    loss.make_value_estimator(gamma=0.9)
    with pytest.raises(ValueError, match="gamma=0.98"):
        lower_bound(loss, rb)
    loss.make_value_estimator(gamma=0.98)
    with pytest.raises(ValueError, match="bound_key"):
        lower_bound(loss, rb, bound_key="other")
    assert lower_bound(loss, rb).value_estimator.tensor_keys.lower_bound == "lower_bound"


def test_a_buffer_that_makes_bounds_makes_them_required():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    assert not lower_bound(loss).value_estimator.require_bound
    rb = DiscountedReturnToGo(GAMMA).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    assert lower_bound(loss, rb).value_estimator.require_bound

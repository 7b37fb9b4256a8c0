"""Randomized tests of ``DiscountedReturnToGo`` against the independent reference in ``rtg_reference``.

After every ``extend``/``add`` the bound stored in each live storage slot is compared with what the
spec says it must be (float tolerance, ``-inf == -inf``), across buffer classes, storages, ways of
attaching the transform, batch layouts, ring-buffer wrap-around, reward floors, MultiStep, checkpoint
round trips and bad input.
"""

from __future__ import annotations

import copy
import itertools
import random

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import (
    LazyMemmapStorage,
    LazyTensorStorage,
    ReplayBuffer,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.envs import Compose, MultiStepTransform, Transform, TransformedEnv

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo

from rtg_reference import (
    Batch,
    MultiStepDelay,
    ReferenceBuffer,
    Step,
    batch_to_tensordict,
    close,
    f32,
    flatten,
    generate_layout,
)

NEG_INF = float("-inf")
RB_CLASSES = ("rb", "tdrb", "tdprb")
STORAGES = ("lazy", "memmap")
ATTACH = ("transform", "compose", "append")
COMBOS = list(itertools.product(RB_CLASSES, STORAGES, ATTACH))
_mm_counter = itertools.count()


# --------------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------------


def make_storage(kind, capacity, tmp_path):
    if kind == "lazy":
        return LazyTensorStorage(capacity)
    return LazyMemmapStorage(capacity, scratch_dir=tmp_path / f"mm{next(_mm_counter)}")


def attached(rb):
    """``rb`` with every DiscountedReturnToGo among its transforms attached (the transform in a Compose, as
    TorchRL users write pipelines, then ``.attach(rb)`` so that it learns where rows land)."""
    for t in list(rb.transform):
        if isinstance(t, DiscountedReturnToGo):
            t.attach(rb)
    return rb


def make_rb(cls, storage, capacity, tmp_path, transforms, attach="compose"):
    """A buffer whose write-time transforms are ``transforms`` (a list, Compose order)."""
    st = make_storage(storage, capacity, tmp_path)
    if cls == "rb":
        ctor = ReplayBuffer
    elif cls == "tdrb":
        ctor = TensorDictReplayBuffer
    elif cls == "tdprb":

        def ctor(**kw):
            return TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, **kw)

    else:
        raise ValueError(cls)
    if attach == "transform":
        assert len(transforms) == 1
        return attached(ctor(storage=st, transform=transforms[0]))
    if attach == "compose":
        return attached(ctor(storage=st, transform=Compose(*transforms)))
    if attach == "append":  # the documented line: attach() appends the transform itself
        rb = ctor(storage=st)
        for t in transforms:
            if isinstance(t, DiscountedReturnToGo):
                t.attach(rb)
            else:
                rb.append_transform(t)
        return rb
    raise ValueError(attach)


def stored(rb):
    """All live slots of the storage, in storage (slot) order."""
    return rb.storage[:]


def describe(item):
    def one(s: Step):
        flags = "T" if s.terminated else ("t" if s.truncated else ("D" if s.done else "."))
        return f"env{s.env}/ep{s.episode}/t{s.t}/id{s.traj_id}/r{s.reward:g}/{flags}"

    if isinstance(item, list):
        return "[" + ", ".join(one(s) for s in item) + "]"
    return one(item)


def check(rb, ref, ctx="", bound_key=LOWER_BOUND_KEY, reward_key=("next", "reward"), dtype=torch.float32):
    assert len(rb) == len(ref), f"{ctx}: len(rb)={len(rb)} but reference has {len(ref)} live slots"
    if len(ref) == 0:
        return
    data = stored(rb)
    assert bound_key in data.keys(True, True), f"{ctx}: bound key {bound_key!r} missing from storage"
    b = data.get(bound_key)
    r = data.get(reward_key)
    assert b.shape == r.shape, f"{ctx}: bound shape {tuple(b.shape)} != reward shape {tuple(r.shape)}"
    assert b.dtype == dtype, f"{ctx}: bound dtype {b.dtype} != {dtype}"
    actual = b.reshape(-1).tolist()
    expected = flatten(ref.expected())
    assert len(actual) == len(expected), f"{ctx}: {len(actual)} stored values, expected {len(expected)}"
    bad = [i for i, (a, e) in enumerate(zip(actual, expected)) if not close(a, e)]
    if bad:
        per_slot = len(expected) // len(ref)
        steps = ref.expected_steps()
        lines = []
        for i in bad[:8]:
            slot, j = divmod(i, per_slot)
            item = steps[slot]
            step = item[j] if isinstance(item, list) else item
            lines.append(f"  slot {slot}[{j}] {describe(step)}: expected {expected[i]!r}, stored {actual[i]!r}")
        raise AssertionError(
            f"{ctx}: {len(bad)} of {len(expected)} stored bounds differ from the reference:\n" + "\n".join(lines)
        )


def choose_capacity(rng, max_items, total_items):
    """Mostly small enough to wrap around (several times), sometimes big enough never to."""
    u = rng.random()
    if u < 0.15:
        return total_items + rng.randint(0, 5)
    if u < 0.5:
        return max_items + rng.randint(0, 3)
    return max_items + rng.randint(0, max(1, total_items // 3))


def drive(rbs, ref, lay, batches, ctx, td_kwargs=None, add_rng=None, sample_rng=None):
    """Write ``batches`` into every buffer of ``rbs`` and check them all after each write.

    With ``sample_rng``, buffers are also sampled now and then between writes (and prioritized ones
    get their priorities updated), which must not disturb the bounds.
    """
    td_kwargs = td_kwargs or {}
    for i, b in enumerate(batches):
        if sample_rng is not None and sample_rng.random() < 0.3:
            for rb in rbs:
                if len(rb):
                    sample = rb.sample(min(5, len(rb)))
                    if isinstance(rb, TensorDictPrioritizedReplayBuffer):
                        sample.set("td_error", torch.rand(sample.shape) + 0.1)
                        rb.update_tensordict_priority(sample)
        for rb in rbs:
            td = batch_to_tensordict(b, has_traj=lay.has_traj, **td_kwargs)
            if b.layout == "add":
                rb.add(td)
            elif add_rng is not None and b.layout in ("flat", "t") and add_rng.random() < 0.5:
                # the same rows, one rb.add (batch_size []) at a time
                for s in b.rows:
                    rb.add(batch_to_tensordict(Batch("add", [s]), has_traj=lay.has_traj, **td_kwargs))
            else:
                rb.extend(td)
        ref.extend(b.items())
        for k, rb in enumerate(rbs):
            check(rb, ref, ctx=f"{ctx} buffer#{k} after write {i}", **_check_kwargs(td_kwargs))


def _check_kwargs(td_kwargs):
    out = {}
    if "reward_key" in td_kwargs:
        out["reward_key"] = td_kwargs["reward_key"]
    if "reward_dtype" in td_kwargs:
        out["dtype"] = td_kwargs["reward_dtype"]
    return out


def check_sample(rb, ref, ctx, bound_key=LOWER_BOUND_KEY):
    if len(rb) == 0:
        return
    k = min(7, len(rb))
    sample, info = rb.sample(k, return_info=True)
    assert bound_key in sample.keys(True, True), f"{ctx}: rb.sample() lacks the bound key"
    assert sample.get(bound_key).shape == sample.get(("next", "reward")).shape
    idx = torch.as_tensor(info["index"]).reshape(-1)
    expected = ref.expected()
    for j, slot in enumerate(idx.tolist()):
        want = expected[slot] if isinstance(expected[slot], list) else [expected[slot]]
        got = sample.get(bound_key)[j].reshape(-1).tolist()
        assert all(close(a, e) for a, e in zip(got, want)), f"{ctx}: sampled slot {slot}: {got} vs {want}"


# --------------------------------------------------------------------------------------------------
# the reference itself, on hand-computed numbers
# --------------------------------------------------------------------------------------------------


def _steps(rewards, end, episode=0, env=0, traj_id=0, start_t=0):
    out = []
    n = len(rewards)
    for k, r in enumerate(rewards):
        last = end is not None and k == n - 1
        out.append(
            Step(
                env=env,
                episode=episode,
                t=start_t + k,
                traj_id=traj_id,
                reward=float(r),
                done=last,
                terminated=last and end == "terminated",
                truncated=last and end == "truncated",
                obs=float(start_t + k),
            )
        )
    return out


def test_reference_hand_computed():
    ref = ReferenceBuffer(10, 0.5)
    ref.extend(_steps([1, 2, 3], "terminated"))
    assert ref.expected() == [2.75, 3.5, 3.0]
    ref = ReferenceBuffer(10, 0.5, reward_floor=-1.0)
    ref.extend(_steps([1, 2], "truncated"))
    assert ref.expected() == [1.5, 1.0]  # 1 + .5*2 + .25*(-1/.5) ; 2 + .5*(-1/.5)
    ref = ReferenceBuffer(10, 0.5)
    ref.extend(_steps([1, 2], "truncated"))
    assert ref.expected() == [NEG_INF, NEG_INF]
    # across extends, and ring wrap-around: capacity 2 keeps only the last two
    ref = ReferenceBuffer(2, 0.5)
    first = _steps([1], None)
    ref.extend(first)
    assert ref.expected() == [NEG_INF]
    ref.extend(_steps([2, 4], "terminated", start_t=1))
    # slots: [step t2 (overwrote t0), step t1]
    assert ref.expected() == [4.0, 4.0]
    # MultiStep delay
    d = MultiStepDelay(3)
    st = _steps(list(range(5)), None)
    assert d.feed(Batch("t", st[:2])) is None
    assert d.feed(Batch("t", st[2:5])) == st[:2]


def test_generator_invariants():
    for seed in range(30):
        lay = generate_layout(seed)
        ids = {}
        last_t = {}
        for b in lay.batches:
            for s in b.steps():
                assert ids.setdefault(s.episode, s.traj_id) == s.traj_id
                assert last_t.get(s.episode, -1) == s.t - 1
                last_t[s.episode] = s.t
        assert len(set(ids.values())) == len(ids), "traj ids must be unique per episode"


# --------------------------------------------------------------------------------------------------
# hand-written cases against the transform
# --------------------------------------------------------------------------------------------------


def _td1(rewards, dones, terms, traj=None):
    n = len(rewards)
    td = TensorDict(
        {
            ("next", "reward"): torch.tensor(rewards, dtype=torch.float32).reshape(n, 1),
            ("next", "done"): torch.tensor(dones).reshape(n, 1),
            ("next", "terminated"): torch.tensor(terms).reshape(n, 1),
            ("next", "truncated"): (torch.tensor(dones) & ~torch.tensor(terms)).reshape(n, 1),
            "observation": torch.zeros(n, 1),
        },
        batch_size=[n],
    )
    if traj is not None:
        td["collector", "traj_ids"] = torch.tensor(traj)
    return td


def test_hand_computed_single_env():
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
    attached(rb)
    rb.extend(_td1([1.0], [False], [False]))
    assert rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF]
    rb.extend(_td1([2.0, 3.0, 5.0], [False, True, False], [False, True, False]))
    got = rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    assert got[:3] == pytest.approx([1 + 1 + 0.75, 2 + 1.5, 3.0])
    assert got[3] == NEG_INF


def test_hand_computed_truncation_floor():
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5, reward_floor=-1.0))
    attached(rb)
    rb.extend(_td1([1.0, 2.0], [False, True], [False, False]))
    assert rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([1.5, 1.0])
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
    attached(rb)
    rb.extend(_td1([1.0, 2.0], [False, True], [False, False]))
    assert rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF, NEG_INF]


def test_hand_computed_interleaved_traj_ids():
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
    attached(rb)
    # ids 7 and 3 interleaved; 7 terminates in the second batch
    rb.extend(_td1([1.0, 10.0, 2.0], [False, False, False], [False, False, False], traj=[7, 3, 7]))
    rb.extend(_td1([20.0, 4.0], [False, True], [False, True], traj=[3, 7]))
    got = rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    assert got == pytest.approx([1 + 1 + 1.0, NEG_INF, 2 + 2.0, NEG_INF, 4.0])


# --------------------------------------------------------------------------------------------------
# the main randomized test
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(252))
def test_random_layouts(seed, tmp_path):
    cls, storage, attach = COMBOS[seed % len(COMBOS)]
    rng = random.Random(1_000_003 * seed + 17)
    lay = generate_layout(seed)
    floor = lay.floor(rng.choice([None, None, 0.0, -1.0, -0.5, -3.0]))  # > 0 is refused on terminating tasks
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    ctx = (
        f"seed={seed} {cls}/{storage}/{attach} layout={lay.layout} N={lay.n_envs} traj={lay.has_traj} "
        f"gamma={lay.gamma} floor={floor} cap={cap} rewards={lay.reward_profile}"
    )
    rb = make_rb(cls, storage, cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=floor)], attach)
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    drive([rb], ref, lay, lay.batches, ctx, sample_rng=rng)
    check_sample(rb, ref, ctx)
    # reading through the buffer (forward transforms applied) also shows the bounds
    assert torch.equal(rb[:].get(LOWER_BOUND_KEY), stored(rb).get(LOWER_BOUND_KEY))


@pytest.mark.parametrize("seed", range(24))
def test_single_transitions_add(seed, tmp_path):
    """rb.add of batch_size-[] transitions (mixed with extends of the same kind of rows)."""
    cls, storage, _ = COMBOS[(seed * 5) % len(COMBOS)]
    rng = random.Random(seed + 99)
    n_envs = rng.choice([1, 1, 2, 3, 5])
    has_traj = n_envs > 1 or rng.random() < 0.5
    if seed % 2:
        lay = generate_layout(seed + 300, layout="add", n_envs=n_envs, has_traj=has_traj)
    else:
        layout = "t" if n_envs == 1 and rng.random() < 0.5 else "flat"
        lay = generate_layout(seed + 300, layout=layout, n_envs=n_envs, has_traj=has_traj, T_max=6)
    floor = lay.floor(rng.choice([None, -1.0, 0.0]))
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    ctx = f"seed={seed} {cls}/{storage} layout={lay.layout} N={n_envs} traj={has_traj} cap={cap}"
    rb = make_rb(cls, storage, cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=floor)])
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    drive([rb], ref, lay, lay.batches, ctx, add_rng=rng)
    check_sample(rb, ref, ctx)


# --------------------------------------------------------------------------------------------------
# MultiStep next to it
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("order", ["rtg_first", "multistep_first"])
@pytest.mark.parametrize("seed", range(12))
def test_multistep_one_step_returns(seed, order, tmp_path):
    """Next to a MultiStepTransform, on either side of it in the list, the bound is the one-step return of
    the rows MultiStep hands on (the ordering rule of earlier versions is gone)."""
    n = 3
    cls, storage, _ = COMBOS[(seed * 7) % len(COMBOS)]
    attach = "compose" if seed % 3 else "append"
    rng = random.Random(seed + 5000)
    layout = "t" if seed % 2 else "nt"
    lay = generate_layout(seed + 5000, layout=layout, first_T_extra=n if layout == "nt" else 0, permute_nt_rows=False)
    floor = lay.floor(rng.choice([None, -1.0, 0.0]))
    # what MultiStep hands on, to size the storage
    pre = MultiStepDelay(n)
    emitted = [pre.feed(b) for b in lay.batches]
    max_items = max([len(e) for e in emitted if e is not None] + [1])
    total = sum(len(e) for e in emitted if e is not None)
    cap = choose_capacity(rng, max_items, max(total, 1))
    ctx = f"seed={seed} {cls}/{storage}/{attach} MultiStep(n={n}) layout={layout} N={lay.n_envs} gamma={lay.gamma} cap={cap}"
    rtg = DiscountedReturnToGo(lay.gamma, reward_floor=floor)
    ms = MultiStepTransform(n, lay.gamma)
    rb = make_rb(cls, storage, cap, tmp_path, [rtg, ms] if order == "rtg_first" else [ms, rtg], attach)
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    delay = MultiStepDelay(n)
    for i, b in enumerate(lay.batches):
        rb.extend(batch_to_tensordict(b, has_traj=lay.has_traj))
        out = delay.feed(b)
        if out is not None:
            ref.extend(out)
        check(rb, ref, ctx=f"{ctx} after extend {i}")
    check_sample(rb, ref, ctx)
    if len(rb):
        # sanity: the storage really holds MultiStep's n-step rewards, so the check above was about
        # the one-step ones
        assert "steps_to_next_obs" in stored(rb).keys()


@pytest.mark.parametrize("seed", range(4))
def test_multistep_custom_reward_key(seed, tmp_path):
    """A custom reward key next to MultiStep: the bound is still the one-step discounted return.

    MultiStep (TorchRL 0.14) sums ``("next", <reward key>)`` over n steps in place and keeps the one-step
    value as ``("next", "original_reward")``, whatever the reward key is called.
    """
    n = 3
    keys = dict(reward_key=("next", "rew2"))
    rng = random.Random(seed + 6100)
    layout = "t" if seed % 2 else "nt"
    lay = generate_layout(seed + 6100, layout=layout, first_T_extra=n, permute_nt_rows=False)
    pre = MultiStepDelay(n)
    emitted = [pre.feed(b) for b in lay.batches]
    max_items = max([len(e) for e in emitted if e is not None] + [1])
    cap = choose_capacity(rng, max_items, sum(len(e) for e in emitted if e is not None))
    rtg = DiscountedReturnToGo(lay.gamma, reward_floor=lay.floor(-1.0), **keys)
    ms = MultiStepTransform(n, lay.gamma, reward_keys=["rew2"])
    rb = make_rb("tdrb", "lazy", cap, tmp_path, [rtg, ms])
    ref = ReferenceBuffer(cap, lay.gamma, lay.floor(-1.0))
    delay = MultiStepDelay(n)
    for i, b in enumerate(lay.batches):
        rb.extend(batch_to_tensordict(b, has_traj=lay.has_traj, **keys))
        out = delay.feed(b)
        if out is not None:
            ref.extend(out)
        check(rb, ref, ctx=f"MultiStep custom reward key seed={seed} extend {i}", reward_key=keys["reward_key"])


# --------------------------------------------------------------------------------------------------
# checkpoints mid-episode
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("how", ["state_dict", "state_dict_nocopy", "torch_save", "dumps"])
@pytest.mark.parametrize("seed", range(10))
def test_checkpoint_round_trip(seed, how, tmp_path):
    cls, storage, attach = COMBOS[(seed * 11 + len(how)) % len(COMBOS)]
    rng = random.Random(seed + 7000)
    lay = generate_layout(seed + 7000, n_batches=rng.randint(6, 16), p_term=rng.choice([0.5, 0.8, 1.0]))
    floor = lay.floor(rng.choice([None, -1.0]))
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    ctx = f"seed={seed} {how} {cls}/{storage}/{attach} layout={lay.layout} N={lay.n_envs} traj={lay.has_traj} cap={cap}"

    def fresh():
        return make_rb(cls, storage, cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=floor)], attach)

    rb1 = fresh()
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    k = rng.randint(1, len(lay.batches) - 1)
    drive([rb1], ref, lay, lay.batches[:k], ctx + " (before checkpoint)")
    rb2 = fresh()
    if how == "state_dict":
        rb2.load_state_dict(copy.deepcopy(rb1.state_dict()))
    elif how == "state_dict_nocopy":
        rb2.load_state_dict(rb1.state_dict())
    elif how == "torch_save":
        torch.save(rb1.state_dict(), tmp_path / "rb.pt")
        rb2.load_state_dict(torch.load(tmp_path / "rb.pt", weights_only=False))
    else:
        rb1.dumps(tmp_path / "ckpt")
        rb2.loads(tmp_path / "ckpt")
    check(rb2, ref, ctx=f"{ctx} right after loading")
    # the interrupted and the uninterrupted buffer both continue to exact bounds
    drive([rb1, rb2], ref, lay, lay.batches[k:], ctx + " (after checkpoint)")
    check_sample(rb2, ref, ctx)


# --------------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("gamma", [1.0, 1.0 + 1e-9, 2.0, -1e-9, -0.5, float("nan"), float("inf")])
def test_bad_gamma(gamma):
    with pytest.raises(ValueError):
        DiscountedReturnToGo(gamma)


@pytest.mark.parametrize("gamma", [0, 0.0, 0.5, 0.999999])
def test_good_gamma(gamma):
    """Every discount in [0, 1) is taken, and the bounds are made with it: a terminated 3-step episode of
    rewards 1, 2, 4 stores 1 + 2 g + 4 g^2, 2 + 4 g and 4 (to float32, rounded down)."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(8), batch_size=3)
    DiscountedReturnToGo(gamma).attach(rb)
    done = torch.tensor([False, False, True]).unsqueeze(-1)
    rb.extend(
        TensorDict(
            {
                "observation": torch.zeros(3, 1),
                "is_init": torch.tensor([True, False, False]).unsqueeze(-1),
                "next": {
                    "reward": torch.tensor([[1.0], [2.0], [4.0]]),
                    "done": done,
                    "terminated": done,
                    "truncated": torch.zeros(3, 1, dtype=torch.bool),
                },
            },
            [3],
        )
    )
    stored = rb.storage.get(slice(0, 3))[LOWER_BOUND_KEY].squeeze(-1).double()
    g = float(gamma)
    exact = torch.tensor([1 + 2 * g + 4 * g * g, 2 + 4 * g, 4.0], dtype=torch.float64)
    assert (stored <= exact).all() and torch.allclose(stored, exact, rtol=1e-6)


def _bad_batch_index(lay):
    """A batch (not the first) holding a step that ends an episode before its last row, if any."""
    for k, b in enumerate(lay.batches[1:], start=1):
        steps = b.steps()
        if any(s.done for s in steps[:-1]):
            return k
    return len(lay.batches) // 2


@pytest.mark.parametrize("problem", ["no_reward", "no_done", "nan_reward_last", "nan_reward_first"])
@pytest.mark.parametrize("seed", range(6))
def test_bad_input_writes_nothing(seed, problem, tmp_path):
    cls, storage, attach = COMBOS[(seed * 13 + len(problem)) % len(COMBOS)]
    rng = random.Random(seed + 9100)
    lay = generate_layout(seed + 9100, n_batches=rng.randint(5, 12), p_term=1.0, max_len=25)
    floor = lay.floor(rng.choice([None, -1.0]))
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    ctx = f"seed={seed} {problem} {cls}/{storage}/{attach} layout={lay.layout} N={lay.n_envs} cap={cap}"
    rb = make_rb(cls, storage, cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=floor)], attach)
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    k = _bad_batch_index(lay)
    drive([rb], ref, lay, lay.batches[:k], ctx)
    before = stored(rb).clone() if len(rb) else None
    len_before = len(rb)

    bad = batch_to_tensordict(lay.batches[k], has_traj=lay.has_traj)
    if problem == "no_reward":
        del bad["next", "reward"]
        errors, word = (KeyError, ValueError), "reward"
    elif problem == "no_done":
        del bad["next", "done"]
        errors, word = (KeyError, ValueError), "done"
    else:
        r = bad.get(("next", "reward"))
        flat = r.view(-1)
        flat[-1 if problem == "nan_reward_last" else 0] = float("nan")
        errors, word = (ValueError,), "nan"
    with pytest.raises(errors) as excinfo:
        rb.extend(bad)
    assert word in str(excinfo.value).lower(), f"{ctx}: error does not name the problem: {excinfo.value!r}"
    assert len(rb) == len_before, f"{ctx}: buffer length changed by a rejected extend"
    # The refused rows leave a gap in their episodes: the rows before it keep no bound.
    ref.cut_pending(lay.batches[k].steps())
    if before is not None:
        after = stored(rb)
        assert torch.equal(after["observation"], before["observation"]), f"{ctx}: storage rows changed"
        a, b = after[LOWER_BOUND_KEY], before[LOWER_BOUND_KEY]
        assert torch.equal(a, b), f"{ctx}: stored bounds changed by a rejected extend"
    check(rb, ref, ctx=f"{ctx} after the rejected extend")
    # the real batch and everything after it still give exact bounds
    drive([rb], ref, lay, lay.batches[k:], ctx + " (after error)")


def test_bad_input_add_nan(tmp_path):
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(20), transform=DiscountedReturnToGo(0.9))
    attached(rb)
    lay = generate_layout(3, layout="add", n_envs=1, has_traj=False, p_term=1.0, n_batches=30)
    ref = ReferenceBuffer(20, 0.9)
    drive([rb], ref, lay, lay.batches[:10], "add")
    bad = batch_to_tensordict(lay.batches[10], has_traj=False)
    bad["next", "reward"] = torch.full_like(bad["next", "reward"], float("nan"))
    with pytest.raises(ValueError):
        rb.add(bad)
    assert len(rb) == len(ref)
    ref.cut_pending(lay.batches[10].steps())  # the refused step leaves a gap in its episode
    drive([rb], ref, lay, lay.batches[10:], "add (after error)")


# --------------------------------------------------------------------------------------------------
# env placement
# --------------------------------------------------------------------------------------------------


def test_env_placement_raises():
    from torchrl.testing.mocking_classes import ContinuousActionVecMockEnv

    with pytest.raises(ValueError, match="replay-buffer transform"):
        env = TransformedEnv(ContinuousActionVecMockEnv(), DiscountedReturnToGo(0.9))
        env.rollout(3)


def test_env_placement_append_raises():
    from torchrl.testing.mocking_classes import ContinuousActionVecMockEnv

    with pytest.raises(ValueError, match="replay-buffer transform"):
        env = TransformedEnv(ContinuousActionVecMockEnv())
        env.append_transform(DiscountedReturnToGo(0.9))
        env.rollout(3)


# --------------------------------------------------------------------------------------------------
# keys and dtypes
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_custom_keys(seed, tmp_path):
    keys = dict(
        reward_key=("next", "rew2"),
        done_key=("next", "d2"),
        terminated_key=("next", "term2"),
        truncated_key=("next", "trunc2"),
        traj_key=("meta", "tid"),
    )
    bound_key = ("bounds", "f") if seed % 2 else "my_bound"
    rng = random.Random(seed)
    lay = generate_layout(seed + 40, layout=rng.choice(["flat", "nt"]), n_envs=rng.randint(2, 4), has_traj=True)
    floor = lay.floor(-1.0 if seed < 2 else None)
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    rb = make_rb(
        RB_CLASSES[seed % 3],
        "lazy",
        cap,
        tmp_path,
        [DiscountedReturnToGo(lay.gamma, bound_key=bound_key, reward_floor=floor, **keys)],
    )
    ref = ReferenceBuffer(cap, lay.gamma, floor)
    for i, b in enumerate(lay.batches):
        rb.extend(batch_to_tensordict(b, has_traj=True, **keys))
        ref.extend(b.items())
        check(rb, ref, ctx=f"custom keys seed={seed} write {i}", bound_key=bound_key, reward_key=keys["reward_key"])
        assert LOWER_BOUND_KEY not in stored(rb).keys(True, True)


@pytest.mark.parametrize("seed", range(4))
def test_float64_rewards(seed, tmp_path):
    rng = random.Random(seed)
    lay = generate_layout(seed + 60)
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    rb = make_rb("tdrb", "lazy", cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=lay.floor(-1.0))])
    ref = ReferenceBuffer(cap, lay.gamma, lay.floor(-1.0))
    drive([rb], ref, lay, lay.batches, f"float64 seed={seed}", td_kwargs={"reward_dtype": torch.float64})


@pytest.mark.parametrize("seed", range(4))
def test_terminated_and_truncated_both_set_is_termination(seed, tmp_path):
    """done & terminated is a termination, whatever truncated says."""
    rng = random.Random(seed)
    lay = generate_layout(seed + 80, p_term=0.7, p_both_flags=0.7)
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    rb = make_rb("tdrb", "lazy", cap, tmp_path, [DiscountedReturnToGo(lay.gamma)])
    ref = ReferenceBuffer(cap, lay.gamma)
    drive([rb], ref, lay, lay.batches, f"both flags seed={seed}")


@pytest.mark.parametrize("seed", range(4))
def test_no_truncated_key(seed, tmp_path):
    """Without a truncated entry, done & ~terminated is still a truncation (spec's definition)."""
    rng = random.Random(seed)
    lay = generate_layout(seed + 90, p_term=0.5)
    cap = choose_capacity(rng, lay.max_items, lay.total_items)
    rb = make_rb("rb", "lazy", cap, tmp_path, [DiscountedReturnToGo(lay.gamma, reward_floor=lay.floor(-0.5))])
    ref = ReferenceBuffer(cap, lay.gamma, lay.floor(-0.5))
    drive([rb], ref, lay, lay.batches, f"no truncated seed={seed}", td_kwargs={"truncated_key": None})


# --------------------------------------------------------------------------------------------------
# data from a real TorchRL collector
# --------------------------------------------------------------------------------------------------


def _random_episode_env_cls():
    from torchrl.data import Composite, Unbounded
    from torchrl.envs import EnvBase

    class RandomEpisodeEnv(EnvBase):
        """Random rewards, terminates with probability ``p_term`` per step."""

        def __init__(self, p_term=0.15, seed=0):
            super().__init__()
            self.p_term = p_term
            self.observation_spec = Composite(observation=Unbounded((1,)))
            self.action_spec = Unbounded((1,))
            self.reward_spec = Unbounded((1,))
            self.gen = torch.Generator().manual_seed(seed)

        def _reset(self, td):
            return TensorDict(
                observation=torch.zeros(1),
                done=torch.zeros(1, dtype=torch.bool),
                terminated=torch.zeros(1, dtype=torch.bool),
            )

        def _step(self, td):
            term = torch.rand(1, generator=self.gen) < self.p_term
            return TensorDict(
                observation=torch.randn(1, generator=self.gen),
                reward=torch.randn(1, generator=self.gen),
                done=term.clone(),
                terminated=term,
            )

        def _set_seed(self, seed):
            self.gen.manual_seed(seed if seed is not None else 0)

    return RandomEpisodeEnv


def _collector_steps(data, counters):
    """Ground truth of a collector batch: an episode is a traj id (the collector's guarantee)."""
    flat = data.reshape(-1)
    ids = flat.get(("collector", "traj_ids")).tolist()
    rew = flat.get(("next", "reward")).reshape(-1).tolist()
    done = flat.get(("next", "done")).reshape(-1).tolist()
    term = flat.get(("next", "terminated")).reshape(-1).tolist()
    trunc = flat.get(("next", "truncated")).reshape(-1).tolist()
    steps = []
    for k in range(len(ids)):
        t = counters.get(ids[k], 0)
        counters[ids[k]] = t + 1
        steps.append(Step(-1, ids[k], t, ids[k], rew[k], bool(done[k]), bool(term[k]), bool(trunc[k]), 0.0))
    return steps


@pytest.mark.parametrize("form", ["nt", "env_major", "time_major"])
def test_real_collector(form, tmp_path):
    from torchrl.collectors import Collector
    from torchrl.envs import SerialEnv, StepCounter

    RandomEpisodeEnv = _random_episode_env_cls()
    n_envs, T = 3, 8
    env = SerialEnv(
        n_envs,
        [
            (lambda i=i: TransformedEnv(RandomEpisodeEnv(p_term=0.12, seed=i), StepCounter(max_steps=9 + 4 * i)))
            for i in range(n_envs)
        ],
    )
    env.set_seed(0)
    collector = Collector(env, policy=None, frames_per_batch=n_envs * T, total_frames=n_envs * T * 12)
    gamma, floor = 0.9, -5.0  # below every reward drawn (a floor above a reward is refused)
    cap = 2 * n_envs if form == "nt" else 2 * n_envs * T + 5
    rb = make_rb("tdrb", "memmap", cap, tmp_path, [DiscountedReturnToGo(gamma, reward_floor=floor)])
    ref = ReferenceBuffer(cap, gamma, floor)
    counters = {}
    saw = set()
    try:
        for i, data in enumerate(collector):
            assert data.shape == (n_envs, T)
            if form == "time_major":
                data_w = data.transpose(0, 1).reshape(-1)
            elif form == "env_major":
                data_w = data.reshape(-1)
            else:
                data_w = data
            steps = _collector_steps(data_w, counters)
            for s in steps:
                if s.done:
                    saw.add("terminated" if s.terminated else "truncated")
            items = [steps[j * T : (j + 1) * T] for j in range(n_envs)] if form == "nt" else steps
            rb.extend(data_w.clone())
            ref.extend(items)
            check(rb, ref, ctx=f"collector {form} batch {i}")
    finally:
        collector.shutdown()
    assert saw == {"terminated", "truncated"}, saw


# --------------------------------------------------------------------------------------------------
# long episodes among many short ones (hundreds of steps, many batches, wrap-around)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "n_envs,gamma,floor,cap",
    [
        (8, 0.9, None, 5000),
        (8, 0.999, -1.0, 700),
        (8, 0.5, -1.0, 5000),
        (8, 1e-6, None, 5000),
        (1, 0.9, None, 2000),
        (1, 0.99, -1.0, 400),
        (1, 0.5, None, 2000),
    ],
)
def test_long_episodes(n_envs, gamma, floor, cap, tmp_path):
    rng = random.Random(f"{n_envs}-{gamma}-{cap}")
    L = 1500
    T = 30
    end_long = "truncated" if floor is not None else "terminated"
    next_id = [100]
    state = {}

    def new_episode(env):
        length = L if env == 0 else rng.randint(1, 3)
        end = end_long if env == 0 else rng.choice(["terminated", "truncated"])
        next_id[0] += 1
        state[env] = dict(id=next_id[0], length=length, t=0, end=end)

    def step(env):
        st = state[env]
        last = st["t"] == st["length"] - 1
        s = Step(
            env=env,
            episode=st["id"],
            t=st["t"],
            traj_id=st["id"],
            reward=f32(rng.gauss(0.0, 1.0) if floor is None else max(floor, rng.gauss(0.0, 1.0))),
            done=last,
            terminated=last and st["end"] == "terminated",
            truncated=last and st["end"] == "truncated",
            obs=float(st["t"]),
        )
        st["t"] += 1
        if last:
            new_episode(env)
        return s

    for e in range(n_envs):
        new_episode(e)
    batches = []
    long_done = 0
    while long_done < 1 or len(batches) < L // T + 2:
        rows = [step(e) for t in range(T) for e in range(n_envs)]  # time-major flat
        long_done += sum(1 for s in rows if s.env == 0 and s.done)
        batches.append(Batch("flat" if n_envs > 1 else "t", rows, order="time_major"))
    rb = make_rb("tdrb", "lazy", cap, tmp_path, [DiscountedReturnToGo(gamma, reward_floor=floor)])
    ref = ReferenceBuffer(cap, gamma, floor)

    for i, b in enumerate(batches):
        rb.extend(batch_to_tensordict(b, has_traj=True))
        ref.extend(b.items())
        if any(s.done and s.env == 0 for s in b.rows) or i % 10 == 0 or i == len(batches) - 1:
            check(rb, ref, ctx=f"long episode N={n_envs} gamma={gamma} cap={cap} batch {i}")
    assert len(rb) == min(cap, sum(b.n_items for b in batches))


# --------------------------------------------------------------------------------------------------
# guards: misuse that would silently write wrong bounds must fail loudly
# --------------------------------------------------------------------------------------------------


def test_one_instance_serves_one_buffer():
    t = DiscountedReturnToGo(0.5)
    first = t.attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    second = ReplayBuffer(storage=LazyTensorStorage(10))
    with pytest.raises(RuntimeError, match="already serves"):
        t.attach(second)
    first.extend(_td1([1.0, 1.0], [False, False], [False, False]))
    assert first.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF, NEG_INF]


@pytest.mark.parametrize("how", ["append_transform", "transform=", "Compose"])
def test_not_attached_raises_with_the_line_to_write(how):
    """A transform alone gets no handle on its buffer: the old one-liner fails and names the right one."""
    rtg = DiscountedReturnToGo(0.5)
    if how == "append_transform":
        rb = ReplayBuffer(storage=LazyTensorStorage(10))
        rb.append_transform(rtg)
    elif how == "transform=":
        rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=rtg)
    else:
        rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=Compose(MultiStepTransform(2, 0.5), rtg))
    with pytest.raises(RuntimeError, match=r"DiscountedReturnToGo\(gamma\)\.attach\(rb\)"):
        rb.extend(_td1([1.0], [True], [True]))
    assert len(rb) == 0


def test_attach_keeps_cursor_and_stores_rows_as_written():
    """Attaching to a buffer that already holds rows: the writer carries on from TorchRL's cursor, old rows
    keep no bound (their column is created with -inf, never TorchRL's default 0.0)."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
    rb.extend(_td1([-1.0, -1.0, -1.0], [False, False, True], [False, False, True]))
    rtg = DiscountedReturnToGo(0.5)
    assert rtg.attach(rb) is rb and rtg in list(rb.transform)
    rb.extend(_td1([-2.0, -2.0], [False, True], [False, True]))
    assert len(rb) == 5
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF] * 3 + [-3.0, -2.0]
    assert rb[:]["index"].tolist() == list(range(5))


def test_empty_then_continue_gives_exact_bounds():
    """After rb.empty() the old rows are gone: the episode's later rows still get their exact bound."""
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
    attached(rb)
    rb.extend(_td1([1.0, 1.0, 1.0], [False] * 3, [False] * 3))
    rb.empty()
    rb.extend(_td1([2.0, 4.0], [False, True], [False, True]))
    assert len(rb) == 2
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([2.0 + 0.5 * 4.0, 4.0])


class DropFirstRow(Transform):
    def _inv_call(self, tensordict):
        return tensordict[1:]


@pytest.mark.parametrize("order", ["before", "after"])
def test_rows_are_bounded_as_stored(order):
    """A write-time transform that changes the rows, on either side of it in the list: the bounds are those of
    the rows as stored (the writer sees them after every transform)."""
    rtg = DiscountedReturnToGo(0.5)
    transforms = (DropFirstRow(), rtg) if order == "before" else (rtg, DropFirstRow())
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(20), transform=Compose(*transforms)))
    rb.extend(_td1([9.0, 1.0, 1.0], [False] * 3, [False] * 3))  # 9.0 is dropped
    rb.extend(_td1([9.0, 2.0], [False, True], [False, True]))  # 9.0 is dropped
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([1 + 0.5 + 0.5, 1 + 1.0, 2.0])


def test_unsupported_writer_and_storage_raise():
    from torchrl.data import TensorDictMaxValueWriter

    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), writer=TensorDictMaxValueWriter(rank_key="reward"))
    with pytest.raises(TypeError, match="round-robin"):
        DiscountedReturnToGo(0.5).attach(rb)
    rb = ReplayBuffer(storage=LazyTensorStorage(10, ndim=2))
    with pytest.raises(TypeError, match="1-D"):
        DiscountedReturnToGo(0.5).attach(rb)
    with pytest.raises(TypeError, match="replay buffer"):
        DiscountedReturnToGo(0.5).attach(LazyTensorStorage(10))


def test_called_outside_a_buffer_raises():
    with pytest.raises(RuntimeError, match="attach"):
        DiscountedReturnToGo(0.5).inv(_td1([1.0], [True], [True]))


def test_integer_and_bfloat16_rewards_give_float_bounds():
    for dtype in (torch.int64, torch.bfloat16):
        rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
        attached(rb)
        td = _td1([-1.0, -1.0, -1.0], [False, False, True], [False, False, True])
        td["next", "reward"] = td["next", "reward"].to(dtype)
        rb.extend(td)
        bound = rb[:][LOWER_BOUND_KEY]
        assert bound.dtype == torch.float32
        assert bound.reshape(-1).tolist() == pytest.approx([-1.75, -1.5, -1.0])


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
def test_half_precision_rewards_never_raise_the_bound(dtype):
    """Half-precision rewards: the bound is stored in float32, rounded toward -inf from the float64 return,
    and stays finite where float16 itself would overflow (a return above 65504)."""
    gamma, n = 0.999, 400
    rewards = torch.full((n,), 300.0).to(dtype)  # the float64 return is about 99 000: +inf in float16
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(n), transform=DiscountedReturnToGo(gamma)))
    td = _td1([0.0] * n, [False] * (n - 1) + [True], [False] * (n - 1) + [True])
    td["next", "reward"] = rewards.view(n, 1)
    rb.extend(td)
    bound = rb[:][LOWER_BOUND_KEY].reshape(-1)
    assert bound.dtype == torch.float32 and torch.isfinite(bound).all()
    exact = [0.0] * n
    ret = 0.0
    for t in range(n - 1, -1, -1):  # the float64 return of the stored (half-precision) rewards
        ret = float(rewards[t]) + gamma * ret
        exact[t] = ret
    assert all(b <= e for b, e in zip(bound.double().tolist(), exact))
    assert bound.double().tolist() == pytest.approx(exact, rel=1e-6)
    assert float(bound[0]) > float(torch.finfo(torch.float16).max)


def test_positive_reward_floor_on_terminating_episodes_is_refused():
    """reward_floor > 0 is valid only if no episode terminates (after a termination the rewards are 0)."""
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.9, reward_floor=1.0)))
    rb.extend(_td1([1.0, 1.0], [False, True], [False, False]))  # truncation only: accepted
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([1.0 + 0.9 * 10.0, 10.0])
    with pytest.raises(ValueError, match="reward_floor"):
        rb.extend(_td1([1.0, 1.0], [False, True], [False, True]))
    assert len(rb) == 2


@pytest.mark.parametrize("invert", [False, True])
def test_sample_time_reward_rewrite(invert):
    """A reward transform at sample time would leave the bound in raw units: refused. At write time (inverted)
    it is applied to the stored rows, and the bound follows."""
    from torchrl.envs import RewardScaling

    rb = DiscountedReturnToGo(0.5).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    rb.append_transform(RewardScaling(0.0, 10.0, in_keys=[("next", "reward")]), invert=invert)
    td = _td1([1.0, 1.0], [False, True], [False, True])
    if not invert:
        with pytest.raises(ValueError, match="invert=True"):
            rb.extend(td)
        assert len(rb) == 0
        return
    rb.extend(td)
    stored_rows = rb.storage[:]
    assert stored_rows["next", "reward"].reshape(-1).tolist() == [10.0, 10.0]
    assert stored_rows[LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([15.0, 10.0])


@pytest.mark.parametrize("drop", ["exclude", "select"])
def test_sample_time_drop_of_the_bound_is_refused(drop):
    from torchrl.envs import ExcludeTransform, SelectTransform

    rb = DiscountedReturnToGo(0.5).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    rb.append_transform(ExcludeTransform(LOWER_BOUND_KEY) if drop == "exclude" else SelectTransform("next"))
    with pytest.raises(ValueError, match="drops or rewrites the bound"):
        rb.extend(_td1([1.0], [True], [True]))
    # excluding it at write time only (inverse=True) cannot drop it: the writer adds it after the transforms
    rb = DiscountedReturnToGo(0.5).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    rb.append_transform(ExcludeTransform(LOWER_BOUND_KEY, inverse=True))
    rb.extend(_td1([1.0], [True], [True]))
    assert rb.sample(1)[LOWER_BOUND_KEY].item() == 1.0


def test_trajectory_ids_never_meet_position_ids():
    """Batches with and without trajectory ids are never joined into one episode."""
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5)))
    rb.extend(_td1([1.0, 1.0], [False, False], [False, False]))  # by position: env 0
    with pytest.raises(ValueError, match="trajectory ids"):
        rb.extend(_td1([4.0], [True], [True], traj=[0]))  # trajectory 0 may be env 0's episode, or another
    assert len(rb) == 2 and rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF, NEG_INF]
    # A refused batch may have been part of the unfinished episode: it is closed without a bound, rather than
    # stitched across the refused rows.
    assert rb.writer.num_pending == 0
    rb.extend(_td1([2.0], [True], [True]))  # env 0 goes on
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF, NEG_INF, 2.0]
    rb.extend(_td1([4.0], [True], [True], traj=[0]))  # nothing pending: trajectory ids from now on
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()[-1] == 4.0


def test_three_dim_batches_without_trajectory_ids_are_refused():
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5)))
    td = _td1([1.0] * 8, [False] * 8, [False] * 8).reshape(2, 2, 2)
    with pytest.raises(ValueError, match="trajectory ids"):
        rb.extend(td)
    td["collector", "traj_ids"] = torch.arange(8).reshape(2, 2, 2)
    rb.extend(td)  # with ids, any layout
    assert len(rb) == 2


def test_old_checkpoint_without_the_bound_column(tmp_path):
    """A buffer saved before the bound was added: it loads, the old rows carry no bound (-inf, not 0.0), and
    new episodes get exact bounds."""
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
    plain.extend(_td1([-1.0, -1.0], [False, True], [False, True]))
    plain.dumps(tmp_path / "old")
    state = plain.state_dict()
    for restore in ("loads", "load_state_dict"):
        rb = DiscountedReturnToGo(0.5).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
        rb.loads(tmp_path / "old") if restore == "loads" else rb.load_state_dict(state)
        rb.extend(_td1([-1.0, -1.0], [False, True], [False, True]))
        assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == [NEG_INF, NEG_INF, -1.5, -1.0], restore


def test_memmap_storage_without_the_bound_column_is_a_clear_error(tmp_path):
    rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(10, scratch_dir=tmp_path / "mm"))
    rb.extend(_td1([-1.0], [True], [True]))
    DiscountedReturnToGo(0.5).attach(rb)
    with pytest.raises(RuntimeError, match="without the bound column"):
        rb.extend(_td1([-1.0], [True], [True]))
    assert len(rb) == 1


def test_never_terminating_task_warns_once(monkeypatch):
    from torchrl_lb.data import ReturnToGoWriter

    monkeypatch.setattr(ReturnToGoWriter, "unbounded_warning_after", 6)
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(50), transform=DiscountedReturnToGo(0.5)))
    truncated = _td1([-1.0] * 3, [False, False, True], [False, False, False])
    with pytest.warns(UserWarning, match="reward_floor="):
        for _ in range(3):
            rb.extend(truncated)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rb.extend(truncated)  # once only
    # with a floor, or once an episode has terminated, no warning
    for floor, td in ((-1.0, truncated), (None, _td1([-1.0], [True], [True]))):
        rb = attached(
            ReplayBuffer(storage=LazyTensorStorage(50), transform=DiscountedReturnToGo(0.5, reward_floor=floor))
        )
        rb.extend(td)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for _ in range(4):
                rb.extend(truncated)


def test_termination_without_done_ends_the_return():
    """Atari's end of life: ``terminated`` without ``done`` must end the return there."""
    rb = ReplayBuffer(
        storage=LazyTensorStorage(10),
        transform=DiscountedReturnToGo(0.5, terminated_key=("next", "end_of_life")),
    )
    attached(rb)
    td = _td1([1.0, 1.0, 1.0], [False, False, True], [False, False, True])
    td["next", "end_of_life"] = torch.tensor([False, True, True]).view(3, 1)
    rb.extend(td)
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([1.5, 1.0, 1.0])


@pytest.mark.parametrize("traj", [True, False])
@pytest.mark.parametrize("floor", [None, -1.0])
def test_reset_is_never_stitched_to_an_unfinished_episode(traj, floor):
    """A row flagged ``is_init`` starts a new episode: earlier unfinished rows of the same env (e.g. after a
    collector reset, or a resumed run with a fresh collector reusing trajectory ids) are closed as truncated."""
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5, reward_floor=floor))
    attached(rb)
    first = _td1([1.0, 1.0], [False, False], [False, False], traj=[0, 0] if traj else None)
    first["is_init"] = torch.tensor([True, False])
    rb.extend(first)
    second = _td1([4.0, 4.0], [False, True], [False, True], traj=[0, 0] if traj else None)
    second["is_init"] = torch.tensor([True, False])
    rb.extend(second)
    got = rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    truncated = [NEG_INF, NEG_INF] if floor is None else [1.0 + 0.5 * 1.0 - 0.25 * 2.0, 1.0 - 0.5 * 2.0]
    assert got == pytest.approx(truncated + [4.0 + 0.5 * 4.0, 4.0])


def test_multistep_appended_later_is_taken_into_account():
    gamma = 0.5
    rtg = DiscountedReturnToGo(gamma)
    rb = rtg.attach(ReplayBuffer(storage=LazyTensorStorage(50)))
    rb.extend(_td1([1.0], [False], [False]))
    rb.append_transform(MultiStepTransform(2, gamma))  # either side of it: the writer sees stored rows
    rb.extend(_td1([1.0] * 6, [False] * 5 + [True], [False] * 5 + [True]))
    rb.extend(_td1([1.0] * 3, [False] * 3, [False] * 3))
    got = rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    # One 7-step episode (the first row was written before MultiStep came): one-step returns, not n-step sums.
    assert got[:7] == pytest.approx([sum(gamma**k for k in range(7 - t)) for t in range(7)])


def test_dim_extend_other_than_zero_raises():
    rb = ReplayBuffer(storage=LazyTensorStorage(10), dim_extend=1)
    with pytest.raises(TypeError, match="dim_extend"):
        DiscountedReturnToGo(0.5).attach(rb)


def test_failed_write_never_stitches_across_the_gap():
    """If the storage refuses a batch, the episodes in it have a gap: their earlier rows keep no bound, and the
    episodes written afterwards are exact."""
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5)))
    rb.extend(_td1([1.0, 1.0], [False, False], [False, False]))
    bad = _td1([1.0], [False], [False])
    bad["observation"] = torch.zeros(1, 3)  # the storage holds [1]-shaped observations: the write fails
    with pytest.raises(Exception):
        rb.extend(bad)
    rb.extend(_td1([2.0, 2.0], [False, True], [False, True]))
    got = rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    assert got[:2] == [NEG_INF, NEG_INF]
    assert got[-2:] == pytest.approx([3.0, 2.0])


def test_non_tensordict_data_raises():
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5))
    attached(rb)
    with pytest.raises(TypeError, match="TensorDict"):
        rb.extend(torch.zeros(3))


def test_wrap_around_never_back_fills_an_overwritten_slot():
    """Slot 0 is overwritten by the episode's last step before the episode ends: its generation moved on, so
    the back-fill of step 0's bound skips it."""
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(4), transform=DiscountedReturnToGo(0.5)))
    rb.extend(_td1([1.0, 2.0, 3.0], [False] * 3, [False] * 3))
    rb.extend(_td1([4.0, 5.0], [False, True], [False, True]))  # wraps: slot 0 now holds the last step
    # Returns of steps 1..4 are 5.125, 6.25, 6.5, 5; step 0's slot was overwritten by step 4.
    assert rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([5.0, 5.125, 6.25, 6.5])


def test_batch_larger_than_the_storage():
    rb = attached(ReplayBuffer(storage=LazyTensorStorage(3), transform=DiscountedReturnToGo(0.5)))
    rb.extend(_td1([1.0] * 5, [False] * 5, [False] * 5))  # rows 0 and 1 are overwritten in the same write
    rb.extend(_td1([2.0], [True], [True]))
    got = rb.storage[:][LOWER_BOUND_KEY].reshape(-1).tolist()  # slots: step 5, step 3, step 4
    assert got == pytest.approx([2.0, 1.0 + 0.5 + 0.5, 1.0 + 1.0])


@pytest.mark.parametrize("floor", [None, -1.0])
def test_end_episodes_closes_pending_as_truncated(floor):
    rb = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5, reward_floor=floor))
    attached(rb)
    rb.extend(_td1([1.0, 2.0], [False, False], [False, False], traj=[3, 3]))
    rb.extend(_td1([4.0], [False], [False], traj=[7]))
    rtg = rb.transform[0]
    rtg.end_episodes()
    assert rtg.num_pending == 0
    got = rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    if floor is None:
        assert got == [NEG_INF] * 3
    else:  # tails closed by r_min / (1 - gamma) = -2
        assert got == pytest.approx([1.0 + 0.5 * 2.0 + 0.25 * -2.0, 2.0 + 0.5 * -2.0, 4.0 + 0.5 * -2.0])
    rb.extend(_td1([5.0], [True], [True], traj=[3]))  # the same id again is a new episode now
    assert rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()[3] == 5.0
    assert got[:2] == rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()[:2]


@pytest.mark.parametrize("how", ["state_dict", "dumps"])
def test_end_episodes_right_after_a_restore(how, tmp_path):
    """A restored buffer closes its pending episodes with the floor before any new write."""

    def fresh():
        return attached(
            ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(0.5, reward_floor=-1.0))
        )

    rb = fresh()
    rb.extend(_td1([1.0, 2.0], [False, False], [False, False], traj=[3, 3]))
    other = fresh()
    if how == "state_dict":
        other.load_state_dict(rb.state_dict())
    else:
        rb.dumps(tmp_path / "ckpt")
        other.loads(tmp_path / "ckpt")
    other.transform[0].end_episodes()
    assert other[:][LOWER_BOUND_KEY].reshape(-1).tolist() == pytest.approx([1.0 + 0.5 * 2.0 + 0.25 * -2.0, 2.0 - 1.0])

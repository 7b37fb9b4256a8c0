"""Write-time discounted return-to-go: the lb-DR lower bound (paper, Section 3.1).

In a deterministic episodic task the discounted return that an episode actually collected from step ``t``,
``f_t = sum_k gamma^k r_{t+k}``, is a lower bound of the optimal value ``Q*(s_t, a_t)``. This module stores
it in the replay buffer next to each transition, as the authors' original implementation does:

* a transition is written at once, with ``f = -inf`` (no bound, the target is left unchanged);
* when its episode terminates, in this or any later ``extend``, the bound of every transition of the episode
  still in storage is filled in place;
* episodes that end by truncation (a time limit) have no valid bound, unless a known reward floor ``r_min``
  closes the tail: ``f_t = partial return + gamma^L r_min / (1 - gamma)``.

Unlike TorchRL's :class:`~torchrl.envs.transforms.Reward2GoTransform`, which treats the tail of every batch and
every truncation as a termination (and so over-estimates with negative rewards), these are true lower bounds.

The transform is the user-facing half: ``DiscountedReturnToGo(gamma).attach(rb)`` puts it among the buffer's
transforms and installs a :class:`~torchrl_lb.data.ReturnToGoWriter`, the half that learns from TorchRL's
round-robin writer where each row lands and back-fills the bounds there (keyed by slot and slot generation).
"""

from __future__ import annotations

import itertools
import math
import threading
import weakref
from fractions import Fraction
from typing import Any

import torch

from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.data.replay_buffers.samplers import ConsumingSampler
from torchrl.data.replay_buffers.storages import TensorStorage
from torchrl.data.replay_buffers.writers import RoundRobinWriter, TensorDictRoundRobinWriter
from torchrl.envs.transforms import Compose, ExcludeTransform, MultiStepTransform, SelectTransform, Transform

from torchrl_lb._keys import LOWER_BOUND_KEY, WRITE_SEQUENCE_KEY
from torchrl_lb.data.writers import ReturnToGoWriter, TensorDictReturnToGoWriter

__all__ = ["DiscountedReturnToGo"]


class DiscountedReturnToGo(Transform):
    """Stores the discounted return-to-go of each transition's episode as a lower bound, at write time.

    A replay-buffer transform (its ``inv`` runs on :meth:`~torchrl.data.ReplayBuffer.extend`). For each
    transition of an episode that ends by *termination*, it writes ``f_t = sum_k gamma^k r_{t+k}`` under
    ``bound_key``, shaped like the reward. Transitions of unfinished or truncated episodes carry ``-inf``.
    Bounds of transitions that are already in storage when their episode terminates are filled in place, so
    there is no lag; slots overwritten by newer data (ring-buffer wrap-around) are never touched.

    Episodes are followed across any number of ``extend`` calls: by trajectory id when ``traj_key`` is in the
    data (what TorchRL collectors write; rows of one trajectory must come in time order in the flattened
    batch, so ``[num_envs, T]`` batches and their env- or time-major flattenings all work), otherwise by
    position (a ``[num_envs, T]`` batch whose env ``i`` is the same env in every call; ``[T]`` is one env).
    An episode ends where ``done`` or ``terminated`` is set. A row flagged by ``init_key`` (TorchRL's
    :class:`~torchrl.envs.InitTracker`) starts a new one: an unfinished episode before it in the same
    trajectory or env (e.g. after a collector reset, or a resumed run whose collector was not restored) is
    closed as truncated, so no return is ever stitched across a reset.

    Args:
        gamma (float): the discount of the loss, in ``[0, 1)``.

    Keyword Args:
        reward_key (NestedKey): the one-step reward. Defaults to ``("next", "reward")``. Next to a
            :class:`~torchrl.envs.MultiStepTransform` the one-step reward it keeps aside
            (``("next", "original_reward")``) is read instead.
        done_key (NestedKey): end of an episode. Defaults to ``("next", "done")``.
        terminated_key (NestedKey): true termination, which ends the episode's return even without ``done``
            (for Atari: end of life). Defaults to ``("next", "terminated")``; if absent,
            ``done & ~truncated`` (or ``done``) is used.
        truncated_key (NestedKey): end by time limit. Defaults to ``("next", "truncated")``.
        traj_key (NestedKey or None): trajectory ids. Defaults to ``("collector", "traj_ids")``; ``None``
            always follows episodes by position.
        init_key (NestedKey or None): marks the first step of an episode. Defaults to ``"is_init"``.
        bound_key (NestedKey): where the bound is written. Defaults to :data:`torchrl_lb.LOWER_BOUND_KEY`.
        reward_floor (float, optional): a known minimum reward ``r_min``. If given, truncated episodes also
            get the bound ``partial return + gamma^L * r_min / (1 - gamma)`` (``L`` steps from ``t`` to the
            truncation, inclusive). ``0`` gives the paper's bound for non-negative rewards (Section 3.2). It is
            valid only if no future reward can be below ``r_min``: an episode that can terminate yields 0
            afterwards, so for episodic tasks ``r_min`` must be ``<= 0`` (a positive one is refused at the
            first termination). Without it, a task whose episodes never terminate gets no bound at all: the
            writer warns once about that.

    Bounds are float32 (float64 for float64 rewards), rounded toward ``-inf`` from the exact discounted return
    of the stored rewards (the float64 recursion tracks its own rounding errors), so that no precision on the way
    raises one.

    What a bound is made with (:meth:`made_with`: gamma, the reward, done and termination keys, the floor) is
    saved with the buffer's state and compared on load, and :func:`~torchrl_lb.lower_bound` compares it with
    the loss's discount and keys.

    Where rows land in storage is known only to the buffer's writer, so the bookkeeping runs there:
    :meth:`attach` adds this transform to a buffer and installs a
    :class:`~torchrl_lb.data.ReturnToGoWriter` (a round-robin writer with slot generations) in place of its
    round-robin writer. The bounds are then computed on the rows as stored, after every other write-time
    transform (a :class:`~torchrl.envs.MultiStepTransform` may sit anywhere in the list), inside the buffer's
    write lock, so concurrent ``extend`` calls and prefetching samplers see exact bounds. The buffer must have
    a 1-D :class:`~torchrl.data.replay_buffers.TensorStorage` (``LazyTensorStorage``, ``LazyMemmapStorage``),
    a round-robin writer and ``dim_extend=0``: the defaults of ``ReplayBuffer``, ``TensorDictReplayBuffer``,
    ``TensorDictPrioritizedReplayBuffer`` and :class:`~torchrl_lb.data.HindsightReplayBuffer`. One instance
    serves one buffer. The unfinished episodes are part of the writer's state, hence of the buffer's
    ``state_dict``/``dumps``; restore the collector with the buffer so that trajectory ids go on.

    A sample-time transform of the same buffer that rewrites the reward (``RewardScaling``, ``RewardClipping``
    on ``("next", "reward")``) would leave the bound in the units of the stored reward, and one that drops the
    bound key would hide it: both are refused, whenever they are added (at the next write, sample or
    :func:`~torchrl_lb.lower_bound`). Transform the reward at write time instead
    (``rb.append_transform(t, invert=True)``): the bound then follows, as it is computed on the stored rows.

    ``rb[i] = rows`` (TorchRL's ``__setitem__``, which runs this transform's ``inv`` but not the writer) stores the
    rows with no bound, and they are never back-filled. Replacing the writer or the storage after :meth:`attach`
    (``rb.set_writer``, ``rb.set_storage``) is refused at the next write or sample. A batch that fails in a
    write-time transform that runs after this one (it runs first when attached last, as :meth:`attach` does) never
    reaches the writer: the next write finds it missing and closes the unfinished episodes without a bound (and
    empties the windows of :func:`~torchrl_lb.transforms.multi_step_transforms`' MultiStep), rather than
    stitching them across it.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, ReplayBuffer
        >>> from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
        >>> rb = ReplayBuffer(storage=LazyTensorStorage(100))
        >>> _ = DiscountedReturnToGo(gamma=0.5).attach(rb)
        >>> def steps(rewards, done):
        ...     n = len(rewards)
        ...     done = torch.tensor(done).view(n, 1)
        ...     return TensorDict({"next": {"reward": torch.tensor(rewards).view(n, 1),
        ...                                 "done": done, "terminated": done.clone()}}, [n])
        >>> _ = rb.extend(steps([1.0, 1.0], [False, False]))  # episode not finished: no bound yet
        >>> rb[:][LOWER_BOUND_KEY].squeeze(-1)
        tensor([-inf, -inf])
        >>> _ = rb.extend(steps([4.0], [True]))  # it terminates: earlier slots are filled in place
        >>> rb[:][LOWER_BOUND_KEY].squeeze(-1)
        tensor([2.5000, 3.0000, 4.0000])

    Placing it in an environment raises an error:

        >>> TransformedEnv(GymEnv("Pendulum-v1"), DiscountedReturnToGo(0.99))  # doctest: +SKIP
        ValueError: DiscountedReturnToGo is a replay-buffer transform...
    """

    ENV_ERR = (
        "DiscountedReturnToGo is a replay-buffer transform: it runs when data is written to a replay "
        "buffer (DiscountedReturnToGo(gamma).attach(rb)), not inside an environment."
    )
    NOT_ATTACHED_ERR = (
        "DiscountedReturnToGo must know where the buffer stores each row, which a transform alone cannot: "
        "instead of rb.append_transform(DiscountedReturnToGo(...)) or ReplayBuffer(transform=...), write\n"
        "    DiscountedReturnToGo(gamma).attach(rb)\n"
        "(with a transform already in the buffer's Compose, call its .attach(rb)). It adds the transform and "
        "installs a ReturnToGoWriter, which fills the bounds where TorchRL's writer puts the rows."
    )
    # A buffer shared between processes would need the writer's state shared too; TorchRL refuses clearly.
    requires_shared_write_state = True

    def __init__(
        self,
        gamma: float,
        *,
        reward_key: NestedKey = ("next", "reward"),
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey = ("next", "terminated"),
        truncated_key: NestedKey = ("next", "truncated"),
        traj_key: NestedKey | None = ("collector", "traj_ids"),
        init_key: NestedKey | None = "is_init",
        bound_key: NestedKey = LOWER_BOUND_KEY,
        reward_floor: float | None = None,
    ) -> None:
        gamma = float(gamma)
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1) for a finite discounted return, got {gamma}.")
        if reward_floor is not None and not math.isfinite(float(reward_floor)):
            raise ValueError(f"reward_floor must be a finite number or None, got {reward_floor}.")
        super().__init__(in_keys=[], out_keys=[])
        self.gamma = gamma
        self.reward_key = unravel_key(reward_key)
        self.done_key = unravel_key(done_key)
        self.terminated_key = unravel_key(terminated_key)
        self.truncated_key = unravel_key(truncated_key)
        self.traj_key = None if traj_key is None else unravel_key(traj_key)
        self.init_key = None if init_key is None else unravel_key(init_key)
        self.bound_key = unravel_key(bound_key)
        self.reward_floor = None if reward_floor is None else float(reward_floor)
        #: The one-step reward as stored: ``("next", "original_reward")`` next to a MultiStepTransform.
        self.read_reward_key = self.reward_key
        self._writer: ReturnToGoWriter | None = None
        self._buffer: weakref.ref | None = None  # the buffer attached to, whose writer must stay ours
        # Per thread, the token of the last batch this transform let through on its way to the writer (None once
        # the writer has it): a token still there at the next write is a batch lost on the way (see _inv_call).
        self._in_flight = threading.local()
        self._tokens = itertools.count()
        self._pipeline: weakref.ref | None = None  # the buffer's transforms, checked when they change
        self._checked_pipeline: tuple[int, ...] = ()

    @property
    def floor_value(self) -> float:
        """``reward_floor / (1 - gamma)``, the value of a tail that earns the floor forever, rounded toward
        ``-inf``; NaN without a floor."""
        if self.reward_floor is None:
            return math.nan
        exact = Fraction(self.reward_floor) / (1 - Fraction(self.gamma))
        value = float(exact)
        return math.nextafter(value, -math.inf) if Fraction(value) > exact else value

    def made_with(self) -> dict[str, Any]:
        """What the bounds are made with: saved with the buffer's state, compared on load and by
        :func:`~torchrl_lb.lower_bound`."""

        def name(key):
            return None if key is None else list(key) if isinstance(key, tuple) else [key]

        return {
            "gamma": self.gamma,
            "reward_floor": self.reward_floor,
            "reward_key": name(self.reward_key),
            "done_key": name(self.done_key),
            "terminated_key": name(self.terminated_key),
            "truncated_key": name(self.truncated_key),
            "traj_key": name(self.traj_key),
            "init_key": name(self.init_key),
            "bound_key": name(self.bound_key),
        }

    # ------------------------------------------------------------- attaching
    def attach(self, rb: ReplayBuffer) -> ReplayBuffer:
        """Makes ``rb`` store this bound: adds this transform to its transforms (unless it is there already)
        and replaces its round-robin writer by a :class:`~torchrl_lb.data.ReturnToGoWriter` that carries on
        from the same cursor. Rows stored before keep no bound. Returns ``rb``."""
        if not isinstance(rb, ReplayBuffer):
            raise TypeError(f"DiscountedReturnToGo.attach takes a TorchRL replay buffer, got {type(rb).__name__}.")
        if self._writer is not None:
            raise RuntimeError(
                "This DiscountedReturnToGo already serves a replay buffer, whose storage it back-fills; give each "
                "buffer its own instance."
            )
        storage, writer = rb.storage, rb.writer
        if not isinstance(storage, TensorStorage) or storage.ndim != 1:
            raise TypeError(
                "DiscountedReturnToGo needs a 1-D TensorStorage (LazyTensorStorage or LazyMemmapStorage), got "
                f"{type(storage).__name__} with ndim={getattr(storage, 'ndim', '?')}."
            )
        if type(writer) not in (RoundRobinWriter, TensorDictRoundRobinWriter):
            raise TypeError(
                "DiscountedReturnToGo replaces the buffer's round-robin writer (the default) by one that fills the "
                f"bounds where it stores rows; got {type(writer).__name__}."
            )
        if isinstance(rb.sampler, ConsumingSampler):
            raise TypeError("DiscountedReturnToGo does not support consuming samplers (they write at free slots).")
        if rb.dim_extend != 0:
            raise TypeError(f"DiscountedReturnToGo needs dim_extend=0, got {rb.dim_extend}.")
        if not any(t is self for t in _inverse_order(rb.transform)):
            rb.append_transform(self)
        new_writer = (
            TensorDictReturnToGoWriter if isinstance(writer, TensorDictRoundRobinWriter) else ReturnToGoWriter
        )(self)
        new_writer.load_state_dict(writer.state_dict())  # the same cursor and write count
        rb.set_writer(new_writer)
        new_writer.forget_stored_bounds()  # rows stored before keep no bound, whatever they carried
        self._writer, self._buffer, self._pipeline = new_writer, weakref.ref(rb), weakref.ref(rb.transform)
        self._checked_pipeline = ()
        self.check_buffer()
        return rb

    @property
    def writer(self) -> ReturnToGoWriter | None:
        """The writer that fills this bound (``None`` until :meth:`attach`)."""
        return self._writer

    @property
    def num_pending(self) -> int:
        """How many stored transitions still wait for their episode to end."""
        return 0 if self._writer is None else self._writer.num_pending

    def end_episodes(self) -> None:
        """Closes every unfinished episode as truncated, e.g. before the collector's envs are reset.

        Their transitions keep ``-inf``, or get the ``reward_floor`` bound, and nothing is left pending.
        """
        if self._writer is not None:
            self._writer.end_episodes()

    # ------------------------------------------------------------ TorchRL API
    def set_container(self, container: Transform | Any) -> None:
        if not isinstance(container, Transform) or container.parent is not None:
            raise ValueError(self.ENV_ERR)
        super().set_container(container)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise ValueError(self.ENV_ERR)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Sampling reads the bound from storage as written; the buffer is checked again, as a transform added
        # since the last write could rewrite the reward.
        if self._writer is not None:
            self.check_buffer()
        return tensordict

    def arrived(self) -> None:
        """Called by the writer when a batch reaches it: this thread has no batch on the way."""
        self._in_flight.token = None

    def _pipeline_transforms(self) -> list[Transform]:
        pipeline = None if self._pipeline is None else self._pipeline()
        return [] if pipeline is None else _inverse_order(pipeline)

    def __getstate__(self) -> dict[str, Any]:
        # The buffer and its transforms, held by weak reference, travel as themselves (a copy or pickle of the
        # buffer holds them anyway) and are held weakly again by the copy; the checks run again on its next write.
        state = super().__getstate__()
        for name in ("_buffer", "_pipeline"):
            state[name] = None if state[name] is None else state[name]()
        state["_checked_pipeline"] = ()
        state["_in_flight"], state["_tokens"] = None, next(self._tokens)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._in_flight, self._tokens = threading.local(), itertools.count(self._tokens)
        for name in ("_buffer", "_pipeline"):
            value = getattr(self, name)
            setattr(self, name, None if value is None else weakref.ref(value))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # The writer computes the rows' bounds once they are stored. Until then they carry none, and no writer's
        # sequence number: rows that reach the storage around the writer (rb[i] = rows) stay so.
        if self.parent is not None:
            raise ValueError(self.ENV_ERR)
        if self._writer is None:
            raise RuntimeError(self.NOT_ATTACHED_ERR)
        self.check_buffer()
        if tensordict is None:
            return None  # swallowed by a transform that ran before (MultiStep's first, short batches)
        if not isinstance(tensordict, TensorDictBase):
            raise TypeError(f"DiscountedReturnToGo writes TensorDicts, got {type(tensordict).__name__}.")
        if tensordict.batch_size.numel() == 0:
            return None  # an empty batch: the buffer stores nothing
        previous = getattr(self._in_flight, "token", None)
        if previous is not None:  # this thread's last batch never reached the writer
            self._writer.recover_lost(_token_stamp(previous), self._pipeline_transforms())
        token = next(self._tokens)
        self._in_flight.token = token
        reward = tensordict.get(self.reward_key, None)
        layout = self._writer.layout
        if reward is not None or layout is not None:
            dtype = (
                layout[2] if layout is not None else (torch.float64 if reward.dtype == torch.float64 else torch.float32)
            )
            shape = reward.shape if reward is not None else (*tensordict.batch_size, *layout[1])
            tensordict.set(self.bound_key, torch.full(shape, -math.inf, dtype=dtype, device=tensordict.device))
        tensordict.set(
            WRITE_SEQUENCE_KEY,
            torch.full(tensordict.batch_size, _token_stamp(token), dtype=torch.long, device=tensordict.device),
        )
        return tensordict

    # ------------------------------------------------------------- pipeline
    def check_buffer(self) -> None:
        """Refuses a buffer whose writer was replaced since :meth:`attach`, or whose transforms rewrite the
        reward or drop the bound when it is sampled (run at every write and sample, and by
        :func:`~torchrl_lb.lower_bound`)."""
        if self._writer is None:
            raise RuntimeError(self.NOT_ATTACHED_ERR)
        buffer = None if self._buffer is None else self._buffer()
        if buffer is not None and buffer.writer is not self._writer:
            raise RuntimeError(
                f"The replay buffer's writer was replaced ({type(buffer.writer).__name__}) after "
                "DiscountedReturnToGo.attach: rows written through it would get no bound, or bounds of other rows. "
                "Set the writer before attaching, or attach a new DiscountedReturnToGo to a new buffer."
            )
        if buffer is not None and buffer.storage is not self._writer.storage:
            raise RuntimeError(
                "The replay buffer's storage was replaced (set_storage) after DiscountedReturnToGo.attach: its rows' "
                "bounds were not made by this transform. Set the storage before attaching."
            )
        self._check_pipeline()

    @property
    def upstream_holds_rows(self) -> bool:
        """Whether another write-time transform of the buffer holds rows back between writes (a
        ``MultiStepTransform``'s window), which a saved buffer state does not keep (read from the buffer's
        transforms as they are now)."""
        pipeline = None if self._pipeline is None else self._pipeline()
        return any(isinstance(t, MultiStepTransform) for t in ([] if pipeline is None else _inverse_order(pipeline)))

    def take_lost_rows(self) -> bool:
        """Whether a batch failed in another write-time transform since the last call (those that record it:
        :func:`~torchrl_lb.transforms.multi_step_transforms`' ``rows_lost``): its rows never reached the writer."""
        pipeline = None if self._pipeline is None else self._pipeline()
        lost = False
        for transform in [] if pipeline is None else _inverse_order(pipeline):
            if getattr(transform, "rows_lost", False):
                transform.rows_lost, lost = False, True
        return lost

    def _check_pipeline(self) -> None:
        """Checks the buffer's other transforms, again whenever they change: which stored reward is the
        one-step one, and no sample-time rewrite of the reward or the bound."""
        pipeline = None if self._pipeline is None else self._pipeline()
        transforms = [] if pipeline is None else _inverse_order(pipeline)
        ids = tuple(map(id, transforms))
        if ids == self._checked_pipeline:
            return
        read_reward_key = self.reward_key
        for transform in transforms:
            if transform is self:
                continue
            if isinstance(transform, MultiStepTransform):
                kept = {unravel_key(("next", key)) for key in transform.done_keys}
                lost = [key for key in (self.done_key, self.terminated_key) if key not in kept]
                if lost:
                    raise ValueError(
                        f"MultiStepTransform(done_keys={transform.done_keys}) gathers {lost} from n steps ahead over "
                        "each row's own flags, so the return-to-go of the same buffer would end its episodes early "
                        "(its bounds would not be returns). List them in its done_keys (torchrl_lb.transforms."
                        "multi_step_transforms does, and keeps a gathered copy for the loss)."
                    )
                # MultiStep rewrites the reward into an n-step sum and keeps the one-step reward aside.
                if self.reward_key in [unravel_key(("next", key)) for key in transform.reward_keys]:
                    read_reward_key = ("next", "original_reward")
                continue
            out_keys = [unravel_key(key) for key in transform.out_keys]
            if self.reward_key in out_keys:
                raise ValueError(
                    f"{type(transform).__name__} rewrites {self.reward_key} when the buffer is sampled, but the bound "
                    "is the return of the stored rewards, so it would stay in their units and no longer bound the "
                    "target. Apply the reward transform at write time instead "
                    f"(rb.append_transform({type(transform).__name__}(...), invert=True)), so that the bound is "
                    "computed on the rewards the loss sees."
                )
            if self.bound_key in out_keys or _drops(transform, self.bound_key):
                raise ValueError(
                    f"{type(transform).__name__} drops or rewrites the bound {self.bound_key!r} when the buffer is "
                    "sampled, so the loss would never see it. Keep that key in the sampled batch."
                )
        self.read_reward_key = read_reward_key
        self._checked_pipeline = ids

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(gamma={self.gamma}, reward_key={self.reward_key}, "
            f"bound_key={self.bound_key}, reward_floor={self.reward_floor}, pending={self.num_pending})"
        )


def _token_stamp(token: int) -> int:
    """The sequence number rows carry on their way to the writer: negative (the writer's are >= 0) and distinct
    per batch (-1 is a slot no row was written to), so that rows stored around the writer can be found."""
    return -token - 2


def _drops(transform: Transform, key: tuple | str) -> bool:
    """Whether ``transform`` removes ``key`` from sampled batches (TorchRL's key-filtering transforms)."""
    key = unravel_key(key)
    prefixes = [key[:i] for i in range(1, len(key) + 1)] if isinstance(key, tuple) else [key]
    prefixes = [p[0] if isinstance(p, tuple) and len(p) == 1 else p for p in prefixes]
    if isinstance(transform, ExcludeTransform):
        return not transform.inverse and any(k in transform.excluded_keys for k in prefixes)
    if isinstance(transform, SelectTransform):
        return not any(k in transform.selected_keys for k in prefixes)
    return False


def _inverse_order(transform: Transform) -> list[Transform]:
    """The transforms of a (nested) Compose in the order their ``inv`` runs on write."""
    if isinstance(transform, Compose):
        return [t for child in reversed(list(transform.transforms)) for t in _inverse_order(child)]
    return [transform]

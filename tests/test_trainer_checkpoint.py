"""The trainer's TorchRL checkpoints: rotation (``checkpoint.keep``), integrity (a missing, truncated or altered file
refuses the resume and is named), the config check (which keys changed), and the collector's trajectory-id pool
(after a resume, new trajectories get ids that no stored row has)."""

import hashlib
import json
import pickle
import re
import shutil
from pathlib import Path

import pytest
import torch
from hydra.errors import ConfigCompositionException
from tensordict import TensorDict
from torchrl.checkpoint import CheckpointError
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from trainer_configs import SMOKE, config, train

from torchrl_lb.collectors import ArrivalOrderTrajIds
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.builders import make_collector
from torchrl_lb.trainer.checkpoint import DIGEST_FILE, VerifiedCheckpoint, config_differences, load_components
from torchrl_lb.trainer.envs import env_factory

RUN = ["algo=dqn", "env=mountaincar", "method=lb_dr", *SMOKE[1:], "total_frames=1000", "checkpoint.every_frames=300"]


def _checkpoints(run_dir: Path) -> list[Path]:
    return sorted((run_dir / "checkpoints").glob("frames-*"))


def _component(checkpoint: Path, name: str) -> Path:
    (path,) = checkpoint.glob(f"components/*-{name}")
    return path


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """One run with checkpoints at 300, 600 and 900 frames (the last 2 kept); tests damage copies of it."""
    run_dir = tmp_path_factory.mktemp("run")
    train(config(*RUN), run_dir=run_dir)
    return run_dir


@pytest.fixture
def run_copy(finished_run, tmp_path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(finished_run, copy)
    return copy


def test_rotation_keeps_the_last_two_by_default(finished_run):
    assert [path.name for path in _checkpoints(finished_run)] == ["frames-000000000600", "frames-000000000900"]
    assert not list((finished_run / "checkpoints").glob(".*"))  # no staging leftovers


def test_rotation_keeps_the_last_keep(tmp_path):
    train(config(*RUN, "checkpoint.every_frames=100", "checkpoint.keep=3"), run_dir=tmp_path)
    assert [path.name for path in _checkpoints(tmp_path)] == [f"frames-000000000{n}00" for n in (7, 8, 9)]


@pytest.mark.parametrize("keep", ["0", "-1"])
def test_keep_must_be_a_positive_integer(keep, tmp_path):
    with pytest.raises(ValueError, match=r"checkpoint.keep must be in \[1, inf\]"):
        train(config(*RUN, f"checkpoint.keep={keep}"), run_dir=tmp_path)
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("keep", ["1.5", "two", "true", "null"])
def test_keep_of_another_type_is_refused_when_composing(keep):
    with pytest.raises(ConfigCompositionException, match="checkpoint.keep"):
        config(*RUN, f"checkpoint.keep={keep}")


def test_deleted_buffer_file_refuses_the_resume(run_copy):
    memmap = _component(_checkpoints(run_copy)[-1], "buffer") / "storage" / "lower_bound.memmap"
    memmap.unlink()
    with pytest.raises(CheckpointError, match=r"corrupt or incomplete.*storage/lower_bound\.memmap is missing"):
        train(config(*RUN, f"resume={run_copy}"))


def test_truncated_buffer_file_refuses_the_resume(run_copy):
    memmap = _component(_checkpoints(run_copy)[-1], "buffer") / "storage" / "lower_bound.memmap"
    data = memmap.read_bytes()
    memmap.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=rf"lower_bound\.memmap has {len(data) // 2} bytes, {len(data)} when"):
        train(config(*RUN, f"resume={run_copy}"))


def test_altered_file_refuses_the_resume(run_copy):
    state = _component(_checkpoints(run_copy)[-1], "optimizer") / "state.pt"
    data = bytearray(state.read_bytes())
    data[-10] ^= 0xFF  # same size
    state.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"optimizer/state\.pt does not have the SHA-256"):
        train(config(*RUN, f"resume={run_copy}"))


def test_missing_digest_file_refuses_the_resume(run_copy):
    (_component(_checkpoints(run_copy)[-1], "collector") / "sha256sums.json").unlink()
    with pytest.raises(CheckpointError, match=r"collector/sha256sums\.json is missing"):
        train(config(*RUN, f"resume={run_copy}"))


def test_unreadable_manifest_refuses_rather_than_resuming_from_an_older_checkpoint(run_copy):
    latest = _checkpoints(run_copy)[-1]
    (latest / "manifest.json").write_text('{"format": "torch')
    with pytest.raises(CheckpointError, match=rf"{latest.name}/manifest\.json is missing or unreadable"):
        train(config(*RUN, f"resume={run_copy}"))


class _TouchesMarker:
    """Unpickled, creates the file ``marker`` (``open(marker, "w")``): code that a checkpoint would run."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def _plant(component: Path, relative: str, payload: bytes) -> None:
    """Writes ``payload`` to ``component/relative`` and records its size and SHA-256 as a tamperer would: the
    digests catch damage, not tampering."""
    (component / relative).parent.mkdir(parents=True, exist_ok=True)
    (component / relative).write_bytes(payload)
    digests = json.loads((component / DIGEST_FILE).read_text())
    digests[relative] = {"size": len(payload), "sha256": hashlib.sha256(payload).hexdigest()}
    (component / DIGEST_FILE).write_text(json.dumps(digests))


def test_a_crafted_prefetch_pickle_is_refused_unread(run_copy, tmp_path):
    """TorchRL's ReplayBuffer.loads unpickles prefetch.pkl; a run writes there only the prefetch state of a buffer
    that does not prefetch, so a resume accepts those bytes alone, before anything is unpickled."""
    marker = tmp_path / "ran"
    buffer = _component(_checkpoints(run_copy)[-1], "buffer")
    assert (buffer / "prefetch.pkl").read_bytes() == pickle.dumps({"version": 1, "capacity": 0, "queue": ()})
    _plant(buffer, "prefetch.pkl", pickle.dumps(_TouchesMarker(marker)))
    with pytest.raises(CheckpointError) as refused:
        train(config(*RUN, f"resume={run_copy}"))
    assert not marker.exists()  # the payload never ran
    assert re.search(
        r"cannot be resumed: .*prefetch\.pkl is not the prefetch state of a buffer that does not "
        r"prefetch",
        str(refused.value),
    )
    with pytest.raises(CheckpointError, match=r"prefetch\.pkl is not the prefetch state"):  # nor loaded directly
        VerifiedCheckpoint(buffer=TensorDictReplayBuffer(storage=LazyTensorStorage(10))).load(
            _checkpoints(run_copy)[-1], components=["buffer"], verify=False
        )
    assert not marker.exists()


@pytest.mark.parametrize("relative", ["storage/next/pickle.pkl", "storage/other.pickle", "writer/prefetch.pkl"])
def test_any_other_pickle_in_a_checkpoint_is_refused_unread(run_copy, tmp_path, relative):
    """TensorDict's memory-map loader unpickles a non-tensor field's pickle.pkl (and a tensorclass's
    other.pickle); a run never writes one, nor a prefetch.pkl with other content: refused, named, before anything
    is loaded."""
    marker = tmp_path / "ran"
    _plant(_component(_checkpoints(run_copy)[-1], "buffer"), relative, pickle.dumps(_TouchesMarker(marker)))
    with pytest.raises(CheckpointError, match=rf"cannot be resumed: .*{re.escape(relative)} is"):
        train(config(*RUN, f"resume={run_copy}"))
    assert not marker.exists()


def test_a_symbolic_link_in_a_checkpoint_is_refused(run_copy, tmp_path):
    buffer = _component(_checkpoints(run_copy)[-1], "buffer")
    outside = tmp_path / "outside"
    shutil.move(buffer / "writer", outside)
    (buffer / "writer").symlink_to(outside, target_is_directory=True)
    with pytest.raises(CheckpointError, match=r"buffer/writer is a symbolic link"):
        train(config(*RUN, f"resume={run_copy}"))


def test_a_prefetching_buffer_is_not_checkpointed(tmp_path):
    """A prefetching buffer's prefetch.pkl holds its queue of sampled batches, which a resume would refuse:
    refused when saving instead, naming the file, rather than after the run."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2, prefetch=2)
    rb.extend(TensorDict({"x": torch.arange(10.0)}, [10]))
    rb.sample()
    with pytest.raises(CheckpointError, match=r"prefetch\.pkl is not the prefetch state of a buffer that does not"):
        VerifiedCheckpoint(buffer=rb).save(tmp_path / "checkpoint")
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    plain.extend(TensorDict({"x": torch.arange(10.0)}, [10]))
    path = VerifiedCheckpoint(buffer=plain).save(tmp_path / "plain")
    restored = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    VerifiedCheckpoint(buffer=restored).load(path)
    assert torch.equal(restored[:]["x"], torch.arange(10.0))


def test_changed_config_is_refused_naming_the_keys_before_loading(run_copy):
    with pytest.raises(ValueError, match=r"another config \(.*method\.name: lb_dr -> none"):
        train(config(*RUN, "method=none", f"resume={run_copy}"))
    cfg = config(*RUN)
    with pytest.raises(ValueError, match=re.escape(f"(algo.lr: {cfg.algo.lr} -> 0.5; seed: {cfg.seed} -> 12345)")):
        train(config(*RUN, "algo.lr=0.5", "seed=12345", f"resume={run_copy}"))


def test_config_differences_name_added_and_removed_keys():
    assert config_differences({"a": {"b": 1, "c": 2}}, {"a": {"b": 1, "d": 3}}) == [
        "a.c: 2 -> <absent>",
        "a.d: <absent> -> 3",
    ]


def test_resume_removes_leftovers_accepts_another_keep_and_gives_new_trajectories_new_ids(run_copy):
    """Resumed from 600 frames (a killed write's staging folder beside it, and another ``keep``), the run writes
    its 900-frame checkpoint again, whose buffer shows the rows collected after the resume with trajectory ids
    above every id stored before: the collector's restored id pool, not a shift by hand."""
    later = _checkpoints(run_copy)[-1]
    shutil.rmtree(later)
    (run_copy / "checkpoints" / f".{later.name}.stage-0123abcd").mkdir()
    train(config(*RUN, "checkpoint.keep=1", f"resume={run_copy}"))
    assert not list((run_copy / "checkpoints").glob(".*"))
    assert [path.name for path in _checkpoints(run_copy)] == [later.name]
    storage = TensorDict.load_memmap(_component(later, "buffer") / "storage")
    ids = storage["collector", "traj_ids"][:900].reshape(-1)
    assert int(ids[600:].min()) > int(ids[:600].max())


def test_collector_state_restores_the_trajectory_id_pool(tmp_path):
    """TorchRL's collector ``state_dict`` carries its trajectory-id pool: a new collector that loads it numbers
    new trajectories past every id handed out before (without it, it starts from 0 again)."""
    cfg = config(*RUN)
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    env.close()

    def ids_of(collector, batches: int) -> torch.Tensor:
        iterator = iter(collector)
        return torch.cat([next(iterator)["collector", "traj_ids"].reshape(-1) for _ in range(batches)])

    def collector(frames_done: int):
        return make_collector(
            cfg.collector,
            cfg.env,
            algo,
            frames_per_batch=cfg.algo.frames_per_batch,
            total_frames=cfg.total_frames,
            init_random_frames=cfg.algo.init_random_frames,
            seed=cfg.seed,
            frames_done=frames_done,
        )

    first = collector(0)
    stored = ids_of(first, 3)
    path = VerifiedCheckpoint(collector=first).save(tmp_path / "checkpoint")
    first.shutdown()
    resumed, fresh = collector(300), collector(300)
    result = VerifiedCheckpoint(collector=resumed).load(path)
    assert result.loaded == {"collector"} and resumed.state_dict()["frames"] == 300
    assert int(ids_of(resumed, 2).min()) > int(stored.max())
    assert int(ids_of(fresh, 2).min()) <= int(stored.max())  # what the restored pool prevents
    resumed.shutdown()
    fresh.shutdown()


def test_a_checkpoint_without_a_component_the_run_needs_is_refused_by_name(tmp_path):
    """A checkpoint written before a component existed (the trajectory-id numbering of worker-process runs)
    cannot resume a run that needs it: refused, naming it, instead of resumed with stored ids that the new
    numbering would hand out again."""
    path = VerifiedCheckpoint(policy=torch.nn.Linear(2, 1)).save(tmp_path / "checkpoint")
    checkpoint = VerifiedCheckpoint(policy=torch.nn.Linear(2, 1)).register("traj_ids", ArrivalOrderTrajIds())
    with pytest.raises(CheckpointError, match="has no 'traj_ids': it was written by an older version"):
        load_components(checkpoint, path, ["policy", "traj_ids"])
    load_components(checkpoint, path, ["policy"])


def test_the_trajectory_numbering_round_trips_through_a_checkpoint(tmp_path):
    numbering = ArrivalOrderTrajIds()
    numbering(
        TensorDict(
            {
                ("collector", "traj_ids"): torch.tensor([[4, 4], [9, 9]]),
                ("next", "done"): torch.tensor([[[False], [False]], [[False], [True]]]),
            },
            [2, 2],
        )
    )
    path = VerifiedCheckpoint(traj_ids=numbering).save(tmp_path / "checkpoint")
    restored = ArrivalOrderTrajIds()
    VerifiedCheckpoint(traj_ids=restored).load(path)
    assert restored.next_id == 2 and restored.open_raw.tolist() == [4] and restored.open_new.tolist() == [0]

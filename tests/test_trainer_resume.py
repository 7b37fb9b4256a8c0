"""Saving a checkpoint changes nothing in training; a run resumed from one starts new episodes there, and logs
afterwards what an uninterrupted run logs whose saves start new episodes too (``checkpoint.reset_envs``); a run
killed with SIGKILL resumes exactly; broken or foreign checkpoints give clear errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from trainer_configs import SMOKE, config, run_logs, train, write_series


ROOT = Path(__file__).resolve().parents[1]
RUN = [
    "algo=dqn",
    "env=mountaincar",
    "method=lb_dr",
    *SMOKE[1:],
    "total_frames=3000",
    "algo.updates_per_batch=10",
    "checkpoint.every_frames=500",
    "eval.every_frames=500",
]
#: Every save also starts new episodes, as a resume does: an interrupted run then logs what it logs uninterrupted.
RESETTING = "checkpoint.reset_envs=true"


def _checkpoints(run_dir: Path) -> list[Path]:
    """The run's complete checkpoints, oldest first (TorchRL's hidden staging entries are not)."""
    return sorted((run_dir / "checkpoints").glob("frames-*"))


def _frames(checkpoint: Path) -> int:
    return int(checkpoint.name.split("-")[1])


def _metrics(run_dir: Path) -> dict[str, dict[int, float]]:
    """Every logged scalar but wall-clock rates, as {name: {step: value}} (last value wins)."""
    return {name: dict(rows) for name, rows in run_logs(run_dir).items()}


def test_sigkill_then_resume_logs_the_same_metrics(tmp_path):
    reference = tmp_path / "reference"
    train(config(*RUN, RESETTING), run_dir=reference)

    killed = tmp_path / "killed"
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "sota-implementations" / "train.py"), *RUN, RESETTING, f"hydra.run.dir={killed}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    deadline = time.monotonic() + 120
    while not _checkpoints(killed):
        assert process.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < deadline, "no checkpoint after 120 s"
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL
    checkpoint_frames = _frames(_checkpoints(killed)[-1])
    assert checkpoint_frames < 3000

    killed_provenance = json.loads((killed / "provenance.json").read_text())
    assert killed_provenance["stopped"] is None and killed_provenance["resumes"] == []  # killed: never stopped
    train(config(*RUN, RESETTING, f"resume={killed}"), run_dir=tmp_path / "unused")
    provenance = json.loads((killed / "provenance.json").read_text())  # the resume is recorded, the start kept
    assert provenance["started"] == killed_provenance["started"] and len(provenance["resumes"]) == 1
    assert provenance["stopped"] is not None and provenance["config_hash"] == killed_provenance["config_hash"]
    assert json.loads((reference / "provenance.json").read_text())["config_hash"] == provenance["config_hash"]
    expected, resumed = _metrics(reference), _metrics(killed)
    assert expected.keys() == resumed.keys()
    for name, values in expected.items():
        after = {step: value for step, value in values.items() if step > checkpoint_frames}
        assert after, name
        assert {step: resumed[name].get(step) for step in after} == after, name


@pytest.mark.parametrize(
    "run",
    [
        ["algo=dqn", "env=mountaincar", "method=lb_dr"],
        ["algo=dqn", "env=cartpole", "method=nstep_lb_dr"],
        ["algo=sac", "env=pendulum", "method=td_lambda"],
        ["experiment=fetch_ddpg_cpu", "env=fetch_reach", "method=lb_dr_gd", "collector=single"],
        ["experiment=pioneer_td3_cpu", "env=pioneer_push", "method=lb_dr_gd"],  # 2 worker processes
    ],
    ids=lambda run: "-".join(part.split("=")[1] for part in run[:3]),
)
def test_saving_checkpoints_changes_nothing_in_training(run, tmp_path):
    """The same run logs the same metrics whether or not it saves (here 4 times): episodes go on across a save,
    including held-back hindsight episodes, n-step windows and sliced trajectories."""
    run = [*run, *SMOKE[1:], "total_frames=1000", "algo.updates_per_batch=3", "eval.every_frames=500"]
    logs = {}
    for every in (0, 200):
        train(config(*run, f"checkpoint.every_frames={every}"), run_dir=tmp_path / str(every))
        logs[every] = _metrics(tmp_path / str(every))
    assert not _checkpoints(tmp_path / "0") and len(_checkpoints(tmp_path / "200")) == 2  # saves at 200-800, keep=2
    assert logs[200] == logs[0]


def test_resume_refuses_a_different_config(tmp_path):
    train(config(*RUN, "total_frames=1000"), run_dir=tmp_path)
    with pytest.raises(ValueError, match="another config"):
        train(config(*RUN, "total_frames=1000", "algo.lr=0.5", f"resume={tmp_path}"))


def test_resume_refuses_a_corrupt_checkpoint(tmp_path):
    train(config(*RUN, "total_frames=1000"), run_dir=tmp_path)
    (loss_file,) = _checkpoints(tmp_path)[-1].glob("components/*-loss/state.pt")
    loss_file.write_bytes(b"not a checkpoint")
    with pytest.raises(RuntimeError, match="corrupt or incomplete"):
        train(config(*RUN, "total_frames=1000", f"resume={tmp_path}"))


def test_resume_without_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="No checkpoint"):
        train(config(*RUN, f"resume={tmp_path}"))


def test_a_mistyped_or_empty_resume_directory_is_refused_without_creating_anything(tmp_path):
    missing = tmp_path / "no-such-run"
    with pytest.raises(FileNotFoundError, match="No checkpoint to resume from") as refused:
        train(config(*RUN, f"resume={missing}"))
    assert not missing.exists()
    assert f"under {missing / 'checkpoints'}: {missing} does not exist" in str(refused.value)
    empty = tmp_path / "empty-run"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="No checkpoint"):
        train(config(*RUN, f"resume={empty}"))
    assert list(empty.iterdir()) == []  # no checkpoints/ (nor anything else) made in it


def _assert_resuming_from_first_checkpoint_logs_the_same(run: list[str], tmp_path: Path) -> dict:
    """Runs ``run`` (saves leave the episodes alone), copies it with its first checkpoint only and resumes the copy,
    which starts new episodes there. Up to the second checkpoint, the resumed metrics must be those of ``run`` with
    ``checkpoint.reset_envs`` (whose saves start new episodes, and whose later saves then differ): a resume goes on
    exactly where a save that resets the envs leaves a run. Returns the reference metrics up to there."""
    import shutil

    saved, reference = tmp_path / "saved", tmp_path / "reference"
    train(config(*run), run_dir=saved)
    train(config(*run, RESETTING), run_dir=reference)
    resumed = tmp_path / "resumed"
    shutil.copytree(saved, resumed)
    first, second = map(_frames, _checkpoints(saved)[:2])
    for later in _checkpoints(resumed)[1:]:
        shutil.rmtree(later)
    for name, rows in run_logs(resumed, rates=True).items():  # the copy's logs end at its checkpoint, as if killed
        write_series(resumed, name, [(step, value) for step, value in rows if step <= first])
    train(config(*run, f"resume={resumed}"))

    def between_saves(metrics: dict) -> dict:
        cut = {
            name: {step: value for step, value in values.items() if first < step <= second}
            for name, values in metrics.items()
        }
        return {name: values for name, values in cut.items() if values}

    between, kept = between_saves(_metrics(reference)), between_saves(_metrics(saved))
    assert any(name.startswith("train/loss") for name in between)
    assert between_saves(_metrics(resumed)) == between
    # (not vacuous: the run that kept its episodes across the save logged something else after it)
    assert kept != between
    return between


def test_fetch_resume_restores_hindsight_buffer_and_observation_statistics(tmp_path):
    """Resuming a HER + lb-DR+GD run (held-back episodes, running observation statistics) from its first
    checkpoint logs what the uninterrupted run logged."""
    run = [
        "experiment=fetch_ddpg_cpu",
        "env=fetch_reach",
        "method=lb_dr_gd",
        "collector=single",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "checkpoint.every_frames=500",
        "eval.every_frames=500",
    ]
    expected = _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)
    assert "train/loss_action_l2" in expected and "lower_bound/frac_goal_bound_higher" in expected


@pytest.mark.parametrize(
    "method,algo,env,every",
    [
        ("nstep_lb_dr", "dqn", "mountaincar", 500),
        ("retrace", "sac", "pendulum", 500),
        ("opt_tight", "dqn", "cartpole", 500),
        (
            "td_lambda",
            "sac",
            "pendulum",
            100,
        ),  # checkpoint inside the first episode: its trajectory id must not come back
        ("nstep", "crossq", "pendulum", 500),  # no target networks, batch-renormalised critics (running statistics)
        ("lb_dr", "redq", "pendulum", 500),
    ],
)
def test_related_methods_resume_exactly(method, algo, env, every, tmp_path):
    """n-step rows held back by MultiStepTransform (dropped at each checkpoint's reset), sub-trajectory
    sampling and stored behaviour log-probabilities all resume to the uninterrupted run's metrics."""
    run = [
        f"algo={algo}",
        f"env={env}",
        f"method={method}",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        f"checkpoint.every_frames={every}",
        "checkpoint.keep=100",
        "eval.every_frames=500",
    ]
    _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)


def test_ou_noise_resumes_exactly(tmp_path):
    """TD3 with Ornstein-Uhlenbeck noise, annealed: the process restarts at the checkpoint's env reset in both
    runs, and its annealed scale is restored."""
    run = [
        "algo=td3",
        "env=pendulum",
        "method=lb_dr",
        "algo.noise=ou",
        "algo.sigma_anneal_frames=1000",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "checkpoint.every_frames=500",
        "checkpoint.keep=100",
        "eval.every_frames=500",
    ]
    _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)


def test_lr_schedule_resumes_exactly(tmp_path):
    """The linear learning-rate schedule is set from the restored frame count: the resumed run follows it."""
    run = [
        *RUN[:3],
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "algo.lr_end=1e-5",
        "checkpoint.every_frames=500",
        "checkpoint.keep=100",
        "eval.every_frames=500",
    ]
    assert "train/lr" in _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)


def test_pioneer_bundle_resumes_exactly_with_two_worker_processes(tmp_path):
    """The goal-task bundles collect with 2 worker processes (multi_sync): resuming TD3 + lb-DR+GD on Pioneer
    Push from its first checkpoint logs what the uninterrupted run logged, as the single-process runs do."""
    run = [
        "experiment=pioneer_td3_cpu",
        "env=pioneer_push",
        "method=lb_dr_gd",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "checkpoint.every_frames=500",
        "eval.every_frames=500",
    ]
    assert config(*run).collector.kind == "multi_sync" and config(*run).collector.num_workers == 2
    expected = _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)
    assert "lower_bound/frac_goal_bound_higher" in expected


def test_sub_trajectory_method_resumes_exactly_with_two_worker_processes(tmp_path):
    """td_lambda samples whole slices with TorchRL's SliceSampler, which packs the rows by trajectory id; with
    2 worker processes the ids are renumbered in arrival order (ArrivalOrderTrajIds, checkpointed), so resuming
    from the first checkpoint logs what the uninterrupted run logged. (With the pool's racy ids, two equal runs
    of this config differed from frame 600 on: BENCHMARKS.md.)"""
    run = [
        "experiment=fetch_ddpg_cpu",
        "env=fetch_push",
        "method=td_lambda",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "checkpoint.every_frames=500",
        "eval.every_frames=500",
    ]
    assert config(*run).collector.kind == "multi_sync" and config(*run).collector.num_workers == 2
    expected = _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)
    assert len(expected["train/loss_value"]) == 5  # frames 600-1000, between the two saves

"""Sweeps through Hydra's launchers: a two-job local parallel multirun end to end, and the cluster launcher
configs composing."""

import subprocess
import sys
from pathlib import Path

from hydra import compose, initialize_config_dir
from trainer_configs import CONFIG_DIR, run_logs

from torchrl_lb.trainer.registry import register_configs


ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "env=cartpole",
    "algo=dqn",
    "total_frames=400",
    "algo.frames_per_batch=100",
    "algo.init_random_frames=200",
    "algo.updates_per_batch=2",
    "algo.batch_size=32",
    "eval.every_frames=200",
    "eval.episodes=1",
    "eval.max_steps=50",
    "progress_bar=false",
    "num_threads=1",
    "checkpoint.every_frames=0",
]


def test_two_job_local_multirun_in_parallel_feeds_the_report(tmp_path):
    sweep = tmp_path / "sweep"
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "sota-implementations" / "train.py"),
            "-m",
            "hydra/launcher=local",
            "method=none,lb_dr",
            *[o for o in TINY if not o.startswith("progress_bar")],
            "progress_bar=true",
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Joblib.Parallel(n_jobs=2" in result.stdout + result.stderr  # the jobs ran in parallel processes
    # progress as whole lines, one per tenth of each run, not two tqdm bars redrawn over each other
    for method in ("none", "lb_dr"):
        assert f"CartPole-v1 dqn/{method} seed 0: 100% (400/400 frames)" in result.stdout.splitlines()
    assert "\r" not in result.stdout + result.stderr
    runs = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    assert runs == ["CartPole-v1_dqn_lb_dr_seed0", "CartPole-v1_dqn_none_seed0"]
    for run in runs:
        assert [step for step, _ in run_logs(sweep / run)["eval/return"]] == [200, 400]
    report = subprocess.run(
        [str(Path(sys.executable).parent / "torchrl-lb-report"), str(sweep), "--threshold", "20"],
        capture_output=True,
        text=True,
        timeout=300,
    )  # the console entry point
    assert report.returncode == 0, report.stderr[-2000:]
    summary = (sweep / "summary.md").read_text()
    # 400 frames do not train CartPole: the baseline table is a ratio, or says plainly that the baseline did not learn
    assert "ratio to none" in summary or "the baseline did not learn" in summary
    assert "P(improvement over none)" in summary
    assert "| lb_dr |" in summary and "| none |" in summary
    assert (sweep / "learning_curves.png").exists() and (sweep / "learning_curves.pdf").exists()


def test_slurm_launcher_config_composes():
    register_configs()  # the schema the config's defaults name; run alone, no other test has stored it
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert (launcher.partition, launcher.cpus_per_task, launcher.timeout_min) == ("gpu", 40, 2880)


def test_local_launcher_config_composes():
    register_configs()  # the schema the config's defaults name; run alone, no other test has stored it
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="config", overrides=["hydra/launcher=local"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_ == "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"
    assert cfg.hydra.launcher.n_jobs == 2


def test_ray_launcher_config_composes():
    """Composes without the plugin (written out in full); launching needs hydra-ray-launcher installed."""
    register_configs()  # the schema the config's defaults name; run alone, no other test has stored it
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["hydra/launcher=ray_cluster", "hydra.launcher.ray.init.address=head:6379"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"
    assert launcher.ray.init.address == "head:6379" and launcher.ray.remote.num_cpus == 1

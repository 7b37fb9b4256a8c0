"""Fixed-seed runs log exactly what they logged when recorded, and every shipped bundle composes to the settings
it had: behaviour changes only on purpose.

The records (``tests/data/fixed_seed_logs.json``, ``composed_configs.json``) are made by
``benchmarks/record_runs.py`` (``make fixtures``), which runs the cases through the command line. A change that
alters a run or a bundle on purpose re-records them, and the diff of ``tests/data/`` is reviewed with it.
"""

import json
import sys

import pytest
from trainer_configs import ROOT, config, parse_series, run_logs, train

sys.path.insert(0, str(ROOT / "benchmarks"))
import record_runs  # noqa: E402

LOGS = json.loads(record_runs.LOGS_FIXTURE.read_text())
CONFIGS = json.loads(record_runs.CONFIGS_FIXTURE.read_text())


def test_the_records_cover_every_case_and_bundle():
    assert sorted(LOGS) == sorted(record_runs.CASES) and sorted(CONFIGS) == record_runs.bundles()


@pytest.mark.parametrize("case", sorted(record_runs.CASES))
def test_fixed_seed_logs_are_unchanged(case, tmp_path):
    train(config(*record_runs.CASES[case], *record_runs.SHORT), run_dir=tmp_path)
    recorded = {name.removesuffix(".csv"): parse_series(text) for name, text in LOGS[case].items()}
    assert run_logs(tmp_path) == recorded


@pytest.mark.parametrize("bundle", record_runs.bundles())
def test_bundles_compose_to_the_settings_they_had(bundle):
    assert record_runs.composed_config(bundle) == CONFIGS[bundle]

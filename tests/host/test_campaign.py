"""The Python side of campaigns (tests/tvc_campaign): a 20-run campaign on a Dask LocalCluster
gives the same 20 results as the same runs done one after the other, and the Slurm array
script runs a campaign's run with the index Slurm gives it (here: set by hand, as sbatch would).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tvc_campaign import Campaign  # noqa: E402

SPEC = """
duration_s = 0.3
runs = 20
seed = 15
sampling = "mc"

[[criterion]]
metric = "tracking.max_deg"
max = 0.75

[[dispersion]]
key = "actuator.*.controller.natural_frequency_rad_s"
distribution = "normal"
mean = 30.0
std = 5.0

[[dispersion]]
key = "standin.steps"
distribution = "choice"
values = [[[0.0, 0.0, 0.0], [0.1, 1.0, 0.0]], [[0.0, 0.0, 0.0], [0.1, 0.5, -0.5]]]
"""


@pytest.fixture()
def spec(tmp_path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def test_twenty_runs_on_a_dask_local_cluster_equal_the_same_runs_done_serially(spec, tmp_path, tvc_hil_bin):
    distributed = pytest.importorskip("distributed")
    serial = Campaign(spec, tmp_path / "serial", binary=tvc_hil_bin)
    on_dask = Campaign(spec, tmp_path / "dask", binary=tvc_hil_bin)
    assert serial.runs == on_dask.runs and len(serial.runs) == 20
    expected = serial.run()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        got = on_dask.run(executor=client)
    assert [r.index for r in got] == list(range(20))
    assert all(r.exit_code in (0, 1) for r in got), [r.output for r in got if r.exit_code not in (0, 1)]
    assert [r.metrics for r in got] == [r.metrics for r in expected]
    for i in range(20):
        a = (tmp_path / "serial" / "runs" / f"{i:06d}" / "metrics.json").read_bytes()
        b = (tmp_path / "dask" / "runs" / f"{i:06d}" / "metrics.json").read_bytes()
        assert a == b, i
    assert (tmp_path / "serial" / "campaign.csv").read_text() == (tmp_path / "dask" / "campaign.csv").read_text()
    # Both outcomes occur: the half-degree steps pass the bound, the one-degree steps do not.
    assert 0 < sum(r.passed for r in got) < 20
    assert on_dask.pending() == []


def test_the_sbatch_array_script_runs_the_run_its_index_names(spec, tmp_path, tvc_hil_bin):
    campaign = Campaign(spec, tmp_path / "c", binary=tvc_hil_bin)
    script = campaign.write_sbatch(tmp_path / "campaign.sbatch", max_parallel=4, partition="debug")
    text = script.read_text()
    assert "#SBATCH --array=0-19%4" in text and "#SBATCH --partition=debug" in text
    assert f"run --manifest {campaign.manifest}" in text and "--index" not in text
    # What Slurm does for array task 7: run the script with SLURM_ARRAY_TASK_ID=7.
    env = dict(os.environ, SLURM_ARRAY_TASK_ID="7")
    proc = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    assert campaign.pending() == [i for i in range(20) if i != 7]


KS_SPEC = """
duration_s = 0.32
runs = 40
seed = 99
sampling = "mc"

[[dispersion]]
key = "standin.steps.1.1"
distribution = "uniform"
min = 0.2
max = 1.0
"""


def test_a_dispersed_step_recovers_its_distribution_in_the_peak_tracking_error(tmp_path, tvc_hil_bin):
    """The default profile steps pitch from 0 to A at 0.3 s. The actuator is at rest when the
    step comes, so the largest tracking error is the step itself: A (less what it moves within
    the cycle, a 1e-3 relative effect). With A ~ U(0.2, 1.0) deg the metric's distribution is
    that uniform: Kolmogorov-Smirnov against it."""
    stats = pytest.importorskip("scipy.stats")
    spec = tmp_path / "ks.toml"
    spec.write_text(KS_SPEC)
    campaign = Campaign(spec, tmp_path / "ks", binary=tvc_hil_bin)
    results = campaign.run()
    peaks = [r.metrics["figures"]["tracking"]["pitch_max_deg"] for r in results]
    assert len(peaks) == 40
    result = stats.kstest(peaks, stats.uniform(loc=0.2, scale=0.8).cdf)
    assert result.pvalue > 0.01, (result, sorted(peaks))
    # It can fail: the same draws are far from U(0.5, 1.3).
    assert stats.kstest(peaks, stats.uniform(loc=0.5, scale=0.8).cdf).pvalue < 0.01


@pytest.mark.parametrize("passed,runs", [(0, 10), (3, 10), (17, 20), (20, 20), (412, 1000)])
def test_the_wilson_interval_matches_scipy(passed, runs):
    stats = pytest.importorskip("scipy.stats")
    from tvc_campaign import wilson_interval

    ci = stats.binomtest(passed, runs).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(passed, runs)
    assert abs(lo - ci.low) < 1e-12 and abs(hi - ci.high) < 1e-12, ((lo, hi), ci)

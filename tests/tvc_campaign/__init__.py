"""Monte-Carlo campaigns of tvc-hil from Python: plan a spec, run its runs on any executor
(a Dask ``distributed.Client`` on a ``LocalCluster``, a scheduler address on a real cluster or
``dask_jobqueue.SLURMCluster``; any ``concurrent.futures`` executor; or serially), and write
the ``sbatch --array`` script that runs the same campaign on Slurm with no Python on the nodes.

Each run is ``tvc-hil run --manifest DIR/manifest.jsonl --index N``: the binary does all the
work and writes ``DIR/runs/NNNNNN`` atomically, so the campaign directory must be on a file
system the workers share. The table (``DIR/campaign.csv``) is written by
``tvc-hil campaign run DIR``, which finds every run complete and only collects them.

    from dask.distributed import Client, LocalCluster
    from tvc_campaign import Campaign

    campaign = Campaign("spec.toml", "out/")      # plans out/ (tvc-hil campaign plan)
    with Client(LocalCluster(n_workers=4)) as client:
        results = campaign.run(executor=client)   # one Dask task per run
    print(sum(r.passed for r in results), "of", len(results), "passed")
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional, Sequence

__all__ = ["Campaign", "RunResult", "run_one", "wilson_interval"]


@dataclass(frozen=True)
class RunResult:
    """What one run left: its exit code (0 passed, 1 failed its criteria, else could not run),
    its ``metrics.json`` (``None`` when it could not run) and the end of its output."""

    index: int
    exit_code: int
    metrics: Optional[dict]
    output: str

    @property
    def passed(self) -> bool:
        return self.exit_code == 0 and bool(self.metrics and self.metrics.get("passed"))


def run_one(binary: str, manifest: str, index: int) -> RunResult:
    """Run line `index` of `manifest` (a module-level function, so Dask can ship it)."""
    env = {k: v for k, v in os.environ.items() if k not in ("SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX")}
    proc = subprocess.run([binary, "run", "--manifest", manifest, "--index", str(index)],
                          capture_output=True, text=True, env=env, stdin=subprocess.DEVNULL)
    metrics_path = Path(manifest).parent / "runs" / f"{index:06d}" / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if proc.returncode in (0, 1) and metrics_path.is_file() else None
    tail = (proc.stdout + proc.stderr)[-2000:]
    return RunResult(index=index, exit_code=proc.returncode, metrics=metrics, output=tail)


class Campaign:
    """A campaign directory planned from `spec` (``tvc-hil campaign plan SPEC --out DIR``)."""

    def __init__(self, spec: os.PathLike | str, directory: os.PathLike | str,
                 binary: os.PathLike | str | None = None):
        self.spec = Path(spec).resolve()
        self.directory = Path(directory).resolve()
        self.binary = str(binary or os.environ.get("TVC_HIL_BIN") or "tvc-hil")
        subprocess.run([self.binary, "campaign", "plan", str(self.spec), "--out", str(self.directory)],
                       check=True, capture_output=True, text=True)
        header, *lines = (self.manifest.read_text().splitlines())
        self.header = json.loads(header)
        self.runs = [json.loads(line) for line in lines if line.strip()]

    @property
    def manifest(self) -> Path:
        return self.directory / "manifest.jsonl"

    def pending(self) -> List[int]:
        """The runs without a complete run directory (a campaign resumes from them)."""
        return [r["index"] for r in self.runs
                if not (self.directory / "runs" / f"{r['index']:06d}" / "metrics.json").is_file()]

    def run(self, executor: Any = None, indices: Optional[Sequence[int]] = None) -> List[RunResult]:
        """Run `indices` (default: the pending runs) on `executor`: anything with
        ``submit(fn, *args)`` returning futures with ``result()`` (a Dask ``Client``, a
        ``concurrent.futures`` executor), or ``None`` to run them one after the other here.
        Then collect the table. Returns the results in index order."""
        todo = list(self.pending() if indices is None else indices)
        args = [(self.binary, str(self.manifest), i) for i in todo]
        if executor is None:
            results = [run_one(*a) for a in args]
        else:
            # pure=False: a re-submitted run (after a crash) is run again, not taken from a cache.
            kwargs = {"pure": False} if _is_dask(executor) else {}
            futures = [executor.submit(run_one, *a, **kwargs) for a in args]
            results = [f.result() for f in futures]
        self.collect()
        return sorted(results, key=lambda r: r.index)

    def collect(self) -> Path:
        """Write ``campaign.csv`` (``tvc-hil campaign run DIR``: every complete run is skipped,
        any left is run here)."""
        subprocess.run([self.binary, "campaign", "run", str(self.directory)], capture_output=True, text=True)
        return self.directory / "campaign.csv"

    def write_sbatch(self, path: os.PathLike | str, *, max_parallel: Optional[int] = None,
                     time_limit: str = "00:30:00", partition: Optional[str] = None,
                     extra: Sequence[str] = ()) -> Path:
        """Write an ``sbatch --array`` script: one array task per run, each calling the binary
        with the manifest (the index from ``SLURM_ARRAY_TASK_ID``). Submit it with
        ``sbatch PATH``; afterwards ``tvc-hil campaign run DIR`` collects the table (and reruns
        any task that did not finish)."""
        n = len(self.runs)
        array = f"0-{n - 1}" + (f"%{max_parallel}" if max_parallel else "")
        lines = [
            "#!/bin/bash",
            f"#SBATCH --job-name=tvc-campaign-{self.directory.name}",
            f"#SBATCH --array={array}",
            "#SBATCH --ntasks=1",
            "#SBATCH --cpus-per-task=1",
            f"#SBATCH --time={time_limit}",
            f"#SBATCH --output={self.directory}/logs/slurm-%A_%a.log",
        ]
        if partition:
            lines.append(f"#SBATCH --partition={partition}")
        lines += [f"#SBATCH {e}" for e in extra]
        lines += [
            "# One run of the campaign: tvc-hil takes its index from SLURM_ARRAY_TASK_ID.",
            f"exec {shlex.quote(self.binary)} run --manifest {shlex.quote(str(self.manifest))}",
            "",
        ]
        (self.directory / "logs").mkdir(parents=True, exist_ok=True)
        path = Path(path)
        path.write_text("\n".join(lines))
        path.chmod(0o755)
        return path


def wilson_interval(passed: int, runs: int, confidence: float = 0.95) -> tuple:
    """The Wilson score interval of a pass rate `passed`/`runs` at `confidence`."""
    from statistics import NormalDist

    if runs <= 0 or not 0 <= passed <= runs:
        raise ValueError(f"need 0 <= passed <= runs and runs > 0, got {passed}/{runs}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = passed / runs
    centre = (p + z * z / (2 * runs)) / (1 + z * z / runs)
    half = z / (1 + z * z / runs) * ((p * (1 - p) / runs + z * z / (4 * runs * runs)) ** 0.5)
    return max(0.0, centre - half), min(1.0, centre + half)


def _is_dask(executor: Any) -> bool:
    return type(executor).__module__.startswith("distributed")

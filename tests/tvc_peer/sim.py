"""Start the tvc-hil simulator as a separate process and read its output files.

The contract: once its bus is open the simulator prints one stdout line
``tvc-hil ready bus=<iface> clock=<stepped|realtime> period_s=<p>``; nothing may be sent before
it. With ``--duration D`` a stepped run ends after round(D/T) cycles, writes its outputs and exits 0.
When its interface is deleted and re-created during a run, the simulator prints
``tvc-hil bus reopened bus=<iface> count=<n>`` once its socket on the new interface is open:
frames sent from then on reach it (before, they are lost).
"""

from __future__ import annotations

import csv
import json
import queue
import subprocess
import threading
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Dict, List, Optional, Sequence

READY_PREFIX = "tvc-hil ready"
REOPENED_PREFIX = "tvc-hil bus reopened"


class SimError(RuntimeError):
    """The simulator process did not behave as the contract says (start-up, exit)."""


@dataclass
class SimResult:
    returncode: int
    stdout: str
    stderr: str
    ready: Dict[str, str]

    def describe(self) -> str:
        return (f"exit code {self.returncode}\n--- stdout ---\n{self.stdout[-4000:]}"
                f"\n--- stderr ---\n{self.stderr[-4000:]}")


def parse_ready(line: str, prefix: str = READY_PREFIX) -> Dict[str, str]:
    """``tvc-hil ready bus=vcan0 clock=stepped period_s=0.001`` -> {"bus": ..., ...}."""
    fields = {}
    for token in line[len(prefix):].split():
        key, sep, value = token.partition("=")
        if sep:
            fields[key] = value
    return fields


def duration_arg(cycles: int, period_s: float) -> str:
    """--duration for exactly `cycles` cycles (the sim runs round(D/T) cycles)."""
    duration = cycles * period_s
    assert round(duration / period_s) == cycles
    return repr(duration)


class SimProcess:
    """``tvc-hil run`` in stepped mode on `iface`, as a context manager that always kills it."""

    def __init__(self, binary, iface: str, *, cycles: int, period_s: float, outdir,
                 config=None, clock: str = "stepped", extra_args: Sequence[str] = (),
                 ready_timeout: float = 60.0):
        self.args: List[str] = [str(binary), "run", "--bus", iface, "--clock", clock,
                                "--duration", duration_arg(cycles, period_s), "--out", str(outdir)]
        if config is not None:
            self.args += ["--config", str(config)]
        self.args += list(extra_args)
        self.ready_timeout = ready_timeout
        self.proc: Optional[subprocess.Popen] = None
        self._stdout_lines: "queue.Queue[Optional[str]]" = queue.Queue()
        self._stdout: List[str] = []
        self._stderr: List[str] = []
        self._threads: List[threading.Thread] = []
        self.ready: Dict[str, str] = {}

    def _pump(self, stream, sink: List[str], lines: Optional[queue.Queue]) -> None:
        for line in iter(stream.readline, ""):
            sink.append(line)
            if lines is not None:
                lines.put(line)
        stream.close()
        if lines is not None:
            lines.put(None)

    def start(self) -> Dict[str, str]:
        """Start the process and wait for its ready line; returns the line's fields."""
        self.proc = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        for stream, sink, lines in ((self.proc.stdout, self._stdout, self._stdout_lines),
                                    (self.proc.stderr, self._stderr, None)):
            t = threading.Thread(target=self._pump, args=(stream, sink, lines), daemon=True)
            t.start()
            self._threads.append(t)
        deadline = time.monotonic() + self.ready_timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise SimError(f"no '{READY_PREFIX}' line on stdout within {self.ready_timeout} s: "
                               f"{' '.join(self.args)}\nstdout so far: {''.join(self._stdout)!r}\n"
                               f"stderr so far: {''.join(self._stderr)!r}")
            try:
                line = self._stdout_lines.get(timeout=remaining)
            except queue.Empty:
                continue
            if line is None:  # stdout closed: the process is ending
                rc = self.proc.wait(timeout=10)
                for t in self._threads:
                    t.join(timeout=5)
                raise SimError(f"simulator ended (exit code {rc}) before printing '{READY_PREFIX}': "
                               f"{' '.join(self.args)}\nstdout: {''.join(self._stdout)!r}\n"
                               f"stderr: {''.join(self._stderr)!r}")
            if line.startswith(READY_PREFIX):
                self.ready = parse_ready(line.strip())
                return self.ready

    def wait_line(self, prefix: str, timeout: float) -> Dict[str, str]:
        """After start(): wait for the next stdout line starting with `prefix` (e.g.
        REOPENED_PREFIX); returns its key=value fields."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise SimError(f"no '{prefix}' line on stdout within {timeout} s\n{self.output_so_far()}")
            try:
                line = self._stdout_lines.get(timeout=remaining)
            except queue.Empty:
                continue
            if line is None:
                raise SimError(f"simulator stdout closed before a '{prefix}' line\n{self.output_so_far()}")
            if line.startswith(prefix):
                return parse_ready(line.strip(), prefix)

    def wait(self, timeout: float = 60.0) -> SimResult:
        """Wait for the process to exit; returns its exit code and output."""
        assert self.proc is not None
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise SimError(f"simulator still running {timeout} s after the last cycle: "
                           f"{' '.join(self.args)}\nstdout: {''.join(self._stdout)[-2000:]!r}\n"
                           f"stderr: {''.join(self._stderr)[-2000:]!r}")
        for t in self._threads:
            t.join(timeout=5)
        return SimResult(rc, "".join(self._stdout), "".join(self._stderr), self.ready)

    def output_so_far(self) -> str:
        return f"stdout: {''.join(self._stdout)[-2000:]!r}\nstderr: {''.join(self._stderr)[-2000:]!r}"

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass

    def __enter__(self) -> "SimProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.kill()


def run_cli(binary, args: Sequence[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the binary to completion (for CLI error tests)."""
    return subprocess.run([str(binary), *args], stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=timeout)


# -- output files (format in the interface contract) -------------------------------------

def read_summary(outdir) -> dict:
    return json.loads((Path(outdir) / "summary.json").read_text())


def read_tx_frames(outdir) -> List[dict]:
    with open(Path(outdir) / "tx_frames.jsonl") as f:
        return [json.loads(line) for line in f if line.strip()]


SIGNALS_COLUMNS = ["cycle", "t_s",
                   "gimbal.pitch_cmd_deg", "gimbal.yaw_cmd_deg", "gimbal.pitch_meas_deg", "gimbal.yaw_meas_deg",
                   "ema1.stroke_true_mm", "ema2.stroke_true_mm", "ema1.stroke_cmd_mm", "ema2.stroke_cmd_mm",
                   "ema1.stroke_rate_mm_s", "ema2.stroke_rate_mm_s",
                   "ema1.motor_speed_true_rad_s", "ema2.motor_speed_true_rad_s",
                   "ema1.motor_torque_n_m", "ema2.motor_torque_n_m", "ema1.force_true_n", "ema2.force_true_n",
                   "ema1.current_a", "ema2.current_a"]


def read_signals_csv(outdir) -> Dict[str, list]:
    """signals.csv as columns of floats ('cycle' as ints)."""
    with open(Path(outdir) / "signals.csv", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        cols: Dict[str, list] = {name: [] for name in header}
        for row in reader:
            if not row:
                continue
            for name, value in zip(header, row):
                cols[name].append(int(value) if name == "cycle" else float(value))
    return cols


class RunFiles:
    """The run directory's files, read once each, for a run record with an `outdir`
    (`bench.BenchRun`, `acme_board.AcmeRun`)."""

    outdir: Path

    @cached_property
    def summary(self) -> dict:
        return read_summary(self.outdir)

    @cached_property
    def signals(self) -> dict:
        return read_signals_csv(self.outdir)

    @cached_property
    def tx_frames(self) -> List[dict]:
        return read_tx_frames(self.outdir)

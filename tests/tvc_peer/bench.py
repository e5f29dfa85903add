"""One stepped bench session end to end: the emulator on the bus, the simulator as a process."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Iterable, List, Mapping, Optional

import numpy as np

from .contract import SimRxModel
from .fc_emulator import FcEmulator, Profile, RawFrame
from .sim import SIGNALS_COLUMNS, RunFiles, SimProcess, SimResult


@dataclass
class BenchRun(RunFiles):
    emu: FcEmulator
    sim: SimResult
    outdir: Path
    cycles: int
    period_s: float
    iface: str

    @cached_property
    def expected_rx(self) -> SimRxModel:
        """The contract's model fed with every frame the peer sent."""
        model = SimRxModel(self.emu.db)
        for f in self.emu.sent:
            model.feed(f.arbitration_id, f.data, f.is_extended)
        return model

    def state_series(self, name: str) -> np.ndarray:
        """A TVC_STATE signal per cycle 0..cycles-1 (as received on the bus)."""
        return np.array([self.emu.states[k].signals[name] for k in range(self.cycles)], dtype=float)

    def state_times(self) -> np.ndarray:
        """Model time of each cycle's TVC_STATE: (k+1)*T."""
        return (np.arange(self.cycles) + 1) * self.period_s

    def common_problems(self, extra_signal_columns_ok: bool = False) -> List[str]:
        """Everything the contract says about any clean stepped run; empty when all holds.
        `extra_signal_columns_ok`: signals.csv may have more columns after the stand's (the
        vehicle model's, with a [vehicle] config)."""
        probs: List[str] = []
        if self.sim.returncode != 0:
            probs.append(f"simulator exit code {self.sim.returncode}, contract: 0 after a full --duration run")
        ready = self.sim.ready
        if ready.get("bus") != self.iface or ready.get("clock") != "stepped":
            probs.append(f"ready line fields {ready}, expected bus={self.iface} clock=stepped")
        try:
            if float(ready.get("period_s", "nan")) != self.period_s:
                probs.append(f"ready line period_s={ready.get('period_s')}, config says {self.period_s}")
        except ValueError:
            probs.append(f"ready line period_s={ready.get('period_s')!r} is not a number")
        probs += self.emu.problems()
        try:
            s = self.summary
        except (OSError, ValueError) as e:
            return probs + [f"summary.json unreadable: {e}"]
        for key, want in (("cycles", self.cycles), ("clock", "stepped"), ("bus", self.iface),
                          ("period_s", self.period_s), ("stop_reason", "duration")):
            if s.get(key) != want:
                probs.append(f"summary.json {key}={s.get(key)!r}, expected {want!r}")
        want_rx = dict(self.expected_rx.counts, sync_gaps=0)
        got_rx = s.get("rx", {})
        for key, want in want_rx.items():
            if got_rx.get(key) != want:
                probs.append(f"summary.json rx.{key}={got_rx.get(key)!r}, expected {want} "
                             f"(from the frames the peer sent)")
        got_tx = s.get("tx", {})
        if got_tx.get("frames") != len(self.emu.received) or got_tx.get("errors") != 0:
            probs.append(f"summary.json tx={got_tx}, the peer received {len(self.emu.received)} frames "
                         f"(expected errors 0)")
        for key in ("timing", "log"):
            if key not in s:
                probs.append(f"summary.json has no {key!r} section")
        try:
            cols = self.signals
            header = list(cols)
            if (header[:len(SIGNALS_COLUMNS)] if extra_signal_columns_ok else header) != SIGNALS_COLUMNS:
                probs.append(f"signals.csv header {list(cols)}, contract: {SIGNALS_COLUMNS}")
            cyc = cols["cycle"]
            if cyc != list(range(self.cycles)):
                probs.append(f"signals.csv has cycles {cyc[:3]}..{cyc[-3:]} ({len(cyc)} rows), "
                             f"expected 0..{self.cycles - 1}")
            else:
                bad_t = [k for k, t in zip(cyc, cols["t_s"]) if abs(t - (k + 1) * self.period_s) > 1e-9]
                if bad_t:
                    probs.append(f"signals.csv t_s != (cycle+1)*T in {len(bad_t)} rows, first cycle {bad_t[0]}")
        except (OSError, ValueError, KeyError, StopIteration) as e:
            probs.append(f"signals.csv unreadable: {e}")
        try:
            timing = (self.outdir / "timing.csv").read_text().splitlines()
            if timing[0].strip() != "cycle,wake_latency_ns,compute_ns,overrun" or len(timing) - 1 != self.cycles:
                probs.append(f"timing.csv: header {timing[0]!r}, {len(timing) - 1} rows (expected {self.cycles})")
        except (OSError, IndexError) as e:
            probs.append(f"timing.csv unreadable: {e}")
        return probs

    def assert_common(self, extra_signal_columns_ok: bool = False) -> None:
        probs = self.common_problems(extra_signal_columns_ok)
        assert not probs, "stepped run broke the contract:\n  " + "\n  ".join(probs[:40])


def describe_lockstep_failure(emu: FcEmulator, sim: SimProcess, error: BaseException) -> str:
    """What to show when a lockstep session breaks off: the error, the cycles completed, the
    last protocol problems the peer saw and the simulator's output (kill it first)."""
    seen = "\n  ".join(emu.problems()[-10:]) or "none"
    return (f"lockstep session failed after {len(emu.states)} cycles: {error}\n"
            f"protocol problems seen before (last 10):\n  {seen}\n"
            f"{sim.output_so_far()}")


def run_stepped(binary, iface: str, dbc_path, config_path, period_s: float, outdir: Path,
                cycles: int, profile: Optional[Profile] = None,
                injections: Optional[Mapping[int, Iterable[RawFrame]]] = None,
                quiet_s: float = 0.05, cycle_timeout: float = 5.0,
                exit_timeout: float = 60.0, emulator: Optional[FcEmulator] = None) -> BenchRun:
    """Start the simulator on `iface` (stepped clock, --duration for `cycles` cycles, --out
    `outdir`, --config `config_path`), drive it with the emulator, wait for its exit.
    `emulator`: a not yet opened FcEmulator to use (e.g. one a closed-loop profile reads from);
    default a new one on `iface` with `dbc_path` and `cycle_timeout`."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    emu = emulator if emulator is not None else FcEmulator(iface, dbc_path, cycle_timeout=cycle_timeout)
    with emu, SimProcess(binary, iface, cycles=cycles, period_s=period_s, outdir=outdir,
                         config=config_path) as sim:
        sim.start()
        try:
            emu.run(cycles, profile, injections, quiet_s=quiet_s)
        except Exception as e:
            sim.kill()
            raise AssertionError(describe_lockstep_failure(emu, sim, e)) from e
        result = sim.wait(exit_timeout)
    return BenchRun(emu, result, outdir, cycles, period_s, iface)

"""Flight-computer emulator for the tvc-hil bench (python-can on SocketCAN + cantools).

It drives the simulator's stepped clock in lockstep. For each cycle k:

1. optionally sends TVC_CMD (sealed with the next alive counter and the CRC),
2. optionally sends raw frames (fault injection: bad CRC, repeated counter, unknown ID,
   wrong DLC, junk), then waits a short quiet time in which nothing may arrive,
3. sends SYNC with SyncCounter = k mod 256,
4. reads frames until TVC_STATE with SimCycle == k mod 65536 (or fails after a timeout).

Every received frame is recorded (arrival order, cycle, ID, raw bytes, decoded signals) and
its CRC and alive counter are checked with the independent Python E2E code. Anything that
breaks the lockstep protocol (a frame between cycles, a TVC_STATE of another cycle, an
unknown ID, a frame of the wrong length) is recorded as an anomaly.

Bench use (the simulator started separately with ``tvc-hil run --bus vcan0 --clock stepped``)::

    cd tests && python -m tvc_peer.fc_emulator --iface vcan0 --cycles 1500 --step-deg 2 --out rx.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import can
import cantools

from .e2e import CounterSender, E2EProfile, StrictCounterMonitor, seal

SYNC_ID = 0x080
TVC_CMD_ID = 0x100
TVC_STATE_ID = 0x180

DEFAULT_DBC = Path(__file__).resolve().parents[2] / "can-protocol" / "dbc" / "tvc_bench.dbc"

Command = Optional[Tuple[float, float]]
Profile = Callable[[int], Command]


class StepTimeout(RuntimeError):
    """The simulator did not answer a SYNC with its TVC_STATE in time."""


@dataclass(frozen=True)
class RawFrame:
    """A frame to inject as is (no sealing)."""

    arbitration_id: int
    data: bytes = b""
    is_extended: bool = False
    note: str = ""


@dataclass
class SentFrame:
    index: int
    cycle: int
    kind: str  # "cmd", "sync" or "raw"
    arbitration_id: int
    is_extended: bool
    data: bytes
    t_mono: float
    note: str = ""


@dataclass
class ReceivedFrame:
    index: int  # arrival order
    cycle: int  # the cycle whose window it arrived in
    t_mono: float
    arbitration_id: int
    is_extended: bool
    data: bytes
    name: Optional[str] = None
    signals: Optional[Dict[str, float]] = None
    e2e_error: Optional[str] = None

    def to_json(self) -> dict:
        return {
            "index": self.index,
            "cycle": self.cycle,
            "id": self.arbitration_id,
            "extended": self.is_extended,
            "name": self.name,
            "data": self.data.hex(),
            "signals": self.signals,
            "e2e_error": self.e2e_error,
        }


class FcEmulator:
    """Lockstep flight-computer peer. Use as a context manager (opens/closes the bus)."""

    def __init__(self, iface: str, dbc_path=DEFAULT_DBC, *, cycle_timeout: float = 5.0,
                 cmd_counter_start: int = 0, interface: str = "socketcan"):
        self.iface = iface
        self.interface = interface  # python-can interface; "virtual" only for the peer's own unit tests
        self.db = cantools.database.load_file(str(dbc_path))
        self.cycle_timeout = cycle_timeout
        self.cmd_msg = self.db.get_message_by_frame_id(TVC_CMD_ID)
        self.sync_msg = self.db.get_message_by_frame_id(SYNC_ID)
        self.state_msg = self.db.get_message_by_frame_id(TVC_STATE_ID)
        self.messages = {m.frame_id: m for m in self.db.messages}
        self.e2e = {fid: p for fid, m in self.messages.items()
                    if (p := E2EProfile.from_message(m)) is not None}
        self.cmd_counter = CounterSender(self.e2e[TVC_CMD_ID].counter_modulus, cmd_counter_start)
        self._rx_counters = {fid: StrictCounterMonitor(p.counter_modulus) for fid, p in self.e2e.items()}
        self.sent: List[SentFrame] = []
        self.received: List[ReceivedFrame] = []
        self.states: Dict[int, ReceivedFrame] = {}  # cycle -> its TVC_STATE
        self.e2e_errors: List[str] = []
        self.anomalies: List[str] = []
        self.bus: Optional[can.BusABC] = None
        self._t0 = time.monotonic()

    # -- bus ---------------------------------------------------------------------------
    def open(self) -> "FcEmulator":
        if self.bus is None:
            self.bus = can.Bus(interface=self.interface, channel=self.iface, receive_own_messages=False)
        return self

    def close(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def __enter__(self) -> "FcEmulator":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- sending -----------------------------------------------------------------------
    def make_cmd(self, pitch_deg: float, yaw_deg: float, counter: int, crc_xor: int = 0) -> bytes:
        """TVC_CMD payload with the given counter; `crc_xor` != 0 corrupts the CRC."""
        data = bytearray(seal(self.cmd_msg, {"PitchCmd": pitch_deg, "YawCmd": yaw_deg}, counter))
        data[self.e2e[TVC_CMD_ID].crc_byte] ^= crc_xor & 0xFF
        return bytes(data)

    def _send(self, cycle: int, kind: str, arbitration_id: int, data: bytes,
              is_extended: bool = False, note: str = "") -> SentFrame:
        assert self.bus is not None, "bus not open"
        msg = can.Message(arbitration_id=arbitration_id, data=bytes(data), is_extended_id=is_extended)
        self.bus.send(msg, timeout=1.0)
        rec = SentFrame(len(self.sent), cycle, kind, arbitration_id, is_extended, bytes(data),
                        time.monotonic() - self._t0, note)
        self.sent.append(rec)
        return rec

    def send_cmd(self, cycle: int, pitch_deg: float, yaw_deg: float) -> SentFrame:
        """A valid TVC_CMD with the next alive counter."""
        data = self.make_cmd(pitch_deg, yaw_deg, self.cmd_counter.take())
        return self._send(cycle, "cmd", TVC_CMD_ID, data, note=f"pitch={pitch_deg} yaw={yaw_deg}")

    def send_sync(self, cycle: int) -> SentFrame:
        data = self.sync_msg.encode({"SyncCounter": cycle % 256})
        return self._send(cycle, "sync", SYNC_ID, data)

    def send_raw(self, cycle: int, frame: RawFrame) -> SentFrame:
        return self._send(cycle, "raw", frame.arbitration_id, frame.data, frame.is_extended, frame.note)

    # -- receiving ---------------------------------------------------------------------
    def _record(self, msg: can.Message, cycle: int) -> ReceivedFrame:
        data = bytes(msg.data)
        rec = ReceivedFrame(len(self.received), cycle, time.monotonic() - self._t0,
                            msg.arbitration_id, bool(msg.is_extended_id), data)
        self.received.append(rec)
        where = f"rx #{rec.index} (cycle {cycle}) id=0x{msg.arbitration_id:03X} data={data.hex()}"
        if msg.is_error_frame or msg.is_remote_frame:
            self.anomalies.append(f"{where}: error or remote frame")
            return rec
        known = self.messages.get(msg.arbitration_id) if not msg.is_extended_id else None
        if known is None:
            self.anomalies.append(f"{where}: ID not in the DBC")
            return rec
        rec.name = known.name
        if len(data) != known.length:
            self.anomalies.append(f"{where}: {known.name} with {len(data)} bytes, DBC says {known.length}")
            return rec
        rec.signals = dict(known.decode(data, decode_choices=False, scaling=True))
        profile = self.e2e.get(msg.arbitration_id)
        if profile is not None:
            problems = []
            expected = profile.compute_crc(data)
            if expected != profile.crc_of(data):
                problems.append(f"CRC 0x{profile.crc_of(data):02X}, expected 0x{expected:02X}")
            counter_fault = self._rx_counters[msg.arbitration_id].check(profile.counter_of(data))
            if counter_fault:
                problems.append(counter_fault)
            if problems:
                rec.e2e_error = "; ".join(problems)
                self.e2e_errors.append(f"{where} {known.name}: {rec.e2e_error}")
        return rec

    def _drain(self, cycle: int, timeout: float, why: str) -> None:
        """Receive for `timeout` s (0: only what is pending); anything that arrives is an anomaly."""
        end = time.monotonic() + timeout
        while True:
            msg = self.bus.recv(timeout=max(0.0, end - time.monotonic()))
            if msg is None:
                return
            rec = self._record(msg, cycle)
            self.anomalies.append(f"rx #{rec.index} id=0x{rec.arbitration_id:03X} arrived {why}")

    def step(self, cycle: int, cmd: Command = None, inject: Sequence[RawFrame] = (),
             quiet_s: float = 0.0) -> ReceivedFrame:
        """One lockstep cycle; returns the TVC_STATE of `cycle`."""
        self._drain(cycle, 0.0, f"before SYNC {cycle} (nothing was asked for)")
        if cmd is not None:
            self.send_cmd(cycle, cmd[0], cmd[1])
        for frame in inject:
            self.send_raw(cycle, frame)
        if inject and quiet_s > 0:
            self._drain(cycle, quiet_s, f"after injected frames, before SYNC {cycle}")
        self.send_sync(cycle)
        want = cycle & 0xFFFF
        deadline = time.monotonic() + self.cycle_timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                got = [r for r in self.received if r.cycle == cycle]
                raise StepTimeout(
                    f"no TVC_STATE with SimCycle={want} within {self.cycle_timeout} s after SYNC {cycle} "
                    f"on {self.iface}; frames received in this cycle: "
                    f"{[(hex(r.arbitration_id), r.data.hex()) for r in got]}")
            msg = self.bus.recv(timeout=remaining)
            if msg is None:
                continue
            rec = self._record(msg, cycle)
            if rec.arbitration_id == TVC_STATE_ID and rec.signals is not None and not rec.is_extended:
                sim_cycle = int(rec.signals["SimCycle"])
                if sim_cycle == want:
                    self.states[cycle] = rec
                    return rec
                self.anomalies.append(f"rx #{rec.index}: TVC_STATE SimCycle={sim_cycle} while waiting for {want}")

    def run(self, cycles: int, profile: Optional[Profile] = None,
            injections: Optional[Mapping[int, Iterable[RawFrame]]] = None,
            start: int = 0, quiet_s: float = 0.05) -> List[ReceivedFrame]:
        """Cycles start..start+cycles-1; `profile(k)` gives the command of cycle k or None."""
        injections = injections or {}
        out = []
        for k in range(start, start + cycles):
            cmd = profile(k) if profile is not None else None
            out.append(self.step(k, cmd, tuple(injections.get(k, ())), quiet_s))
        return out

    # -- results -----------------------------------------------------------------------
    def problems(self) -> List[str]:
        return self.e2e_errors + self.anomalies

    def assert_clean(self) -> None:
        probs = self.problems()
        assert not probs, f"{len(probs)} protocol problems seen by the peer:\n" + "\n".join(probs[:40])

    def write_jsonl(self, path) -> None:
        with open(path, "w") as f:
            for rec in self.received:
                f.write(json.dumps(rec.to_json()) + "\n")


def step_profile(step_deg: float, step_at: int = 50, yaw_deg: float = 0.0) -> Profile:
    """0 deg before cycle `step_at`, then (step_deg, yaw_deg); a command every cycle."""
    def profile(k: int) -> Command:
        return (0.0, 0.0) if k < step_at else (step_deg, yaw_deg)
    return profile


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvc_peer.fc_emulator", description=__doc__.split("\n\n")[0])
    ap.add_argument("--iface", default="vcan0", help="SocketCAN interface (default vcan0)")
    ap.add_argument("--cycles", type=int, required=True, help="number of SYNC cycles to run")
    ap.add_argument("--step-deg", type=float, default=2.0, help="pitch step command, deg (default 2)")
    ap.add_argument("--step-at", type=int, default=50, help="first cycle of the step (default 50)")
    ap.add_argument("--yaw-deg", type=float, default=0.0, help="yaw command during the step, deg")
    ap.add_argument("--dbc", default=str(DEFAULT_DBC), help="DBC file (default: the shipped one)")
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for each TVC_STATE")
    ap.add_argument("--out", help="write every received frame as JSON lines to this file")
    ap.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    args = ap.parse_args(argv)

    emu = FcEmulator(args.iface, args.dbc, cycle_timeout=args.timeout, interface=args.interface)
    t0 = time.monotonic()
    rc = 0
    try:
        with emu:
            emu.run(args.cycles, step_profile(args.step_deg, args.step_at, args.yaw_deg), quiet_s=0.0)
    except StepTimeout as e:
        print(f"error: {e}", file=sys.stderr)
        rc = 2
    except OSError as e:
        print(f"error: cannot use CAN interface {args.iface!r}: {e} "
              f"(create it first, see vcan-setup/)", file=sys.stderr)
        return 2
    wall = time.monotonic() - t0
    if args.out:
        emu.write_jsonl(args.out)
    last = emu.states.get(max(emu.states)) if emu.states else None
    print(f"cycles completed: {len(emu.states)} of {args.cycles} in {wall:.2f} s")
    print(f"frames sent: {len(emu.sent)}, received: {len(emu.received)}")
    if last is not None:
        print(f"last TVC_STATE: cycle {last.cycle} pitch {last.signals['Pitch']:.3f} deg "
              f"yaw {last.signals['Yaw']:.3f} deg")
    print(f"E2E errors: {len(emu.e2e_errors)}, protocol anomalies: {len(emu.anomalies)}")
    for p in emu.problems()[:20]:
        print(f"  {p}")
    if rc == 0 and emu.problems():
        rc = 1
    return rc


if __name__ == "__main__":
    sys.exit(main())

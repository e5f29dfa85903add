"""The example ACME EMA-FD board, emulated: a controller board of another protocol than ours.

`configs/boards/acme-ema-fd.dbc` describes a fictional dual-axis EMA controller whose firmware
speaks CAN FD with 29-bit identifiers, Motorola signals and AUTOSAR E2E profile 1;
`configs/boards/acme-ema-fd.toml` maps it onto the simulator (`configs/callisto-acme-fd.toml`
runs the CALLISTO stand with both EMAs at the `ema_controller` cut point on it). This module
plays that board, written from the DBC and the AUTOSAR profile alone:

- cantools encodes and decodes the DBC's frames; `autosar-e2e` (module `e2e`, the independent
  reference) protects what the board sends and checks what it receives:
  - `ACT_DEMAND` (0x18FF1010, FD, 12 bytes), board → simulator: profile 1 variant 1C, data ID
    0x1A5 in nibble mode (the high byte's low nibble travels in `DataIdNib`), alive counter
    `AliveCnt` 0..14 (15 is invalid);
  - `ACT_FEEDBACK` (0x18FF2010, FD with bit-rate switch, 64 bytes), simulator → board: variant
    1A, data ID 0x2B6 in both-bytes mode;
  - `ACT_STATUS_SLOW` (0x18FF3010, classic 8 bytes, unprotected), simulator → board.
- The board runs the same cascade per axis as `tvc_peer.ema_board.BoardDesign` (a P position
  loop on the stroke gives a motor speed reference, a P speed loop the torque), axis A = EMA1,
  axis B = EMA2, and sends both torques in one `ACT_DEMAND` (`BoardMode` = 2) per cycle.
- Lockstep with the simulator's stepped clock: this protocol has no SYNC, each accepted
  `ACT_DEMAND` starts one cycle. The board sends demand k, waits for the `ACT_FEEDBACK` of
  cycle k (`SimCycle` = k), decodes counts, rpm and µm back to SI and computes demand k+1
  from it.

`AcmeRxModel` is the contract's account of what the simulator's receive counters must show for
the frames the board sent (an independent model, used for expectations only).

Bench use, against a simulator started separately (``tvc-hil run --config
configs/callisto-acme-fd.toml --bus vcan0 --clock stepped --duration 1 --sync-timeout 60``: it
gives up after --sync-timeout without a demand, 10 s by default, which the board's imports can
take in the VM), on an interface with MTU 72 (``sudo vcan-setup/vcan-up.sh --fd vcan0``)::

    cd tests && python -m tvc_peer.acme_board --iface vcan0 --cycles 1000 --step-a-mm 5
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import can
import cantools
import e2e.p01 as p01

from .e2e import ContractReceiver
from .ema_board import BoardDesign, StrokeAxisPlant
from .sim import RunFiles, SimProcess, SimResult

REPO_ROOT = Path(__file__).resolve().parents[2]
ACME_DBC = REPO_ROOT / "configs" / "boards" / "acme-ema-fd.dbc"
ACME_CONFIG = REPO_ROOT / "configs" / "callisto-acme-fd.toml"

DEMAND_ID = 0x18FF1010
FEEDBACK_ID = 0x18FF2010
STATUS_SLOW_ID = 0x18FF3010
DEMAND_DATA_ID = 0x1A5  # nibble mode: low byte in the CRC, 0x1 in DataIdNib
FEEDBACK_DATA_ID = 0x2B6  # both bytes in the CRC
COUNTER_MODULUS = 15  # profile 1: 0..14; 15 is invalid
INVALID_COUNTER = 15
BOARD_MODE_RUN = 2
COUNTS_PER_TURN = 65536
AXES = ("A", "B")  # A = EMA1 (pitch), B = EMA2 (yaw)


class AcmeError(RuntimeError):
    """The session broke off (no feedback in time, bus trouble)."""


def rpm_to_rad_s(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


def counts_to_rad(counts: float) -> float:
    return counts * 2.0 * math.pi / COUNTS_PER_TURN


@dataclass(frozen=True)
class AxisFeedback:
    """One axis of an ACT_FEEDBACK, in SI units."""
    resolver_counts: int
    resolver_rad: float  # 0..2π, wrapped
    speed_rad_s: float
    stroke_m: float
    stroke_rate_m_s: float
    phase_currents_a: Tuple[float, float, float]
    load_n: float
    torque_n_m: float


class AcmeCodec:
    """The ACME DBC's frames: cantools for the signals, autosar-e2e for the protection."""

    def __init__(self, dbc_path=ACME_DBC):
        self.db = cantools.database.load_file(str(dbc_path))
        self.demand = self.db.get_message_by_frame_id(DEMAND_ID)
        self.feedback = self.db.get_message_by_frame_id(FEEDBACK_ID)
        self.status_slow = self.db.get_message_by_frame_id(STATUS_SLOW_ID)
        for m, length, fd in ((self.demand, 12, True), (self.feedback, 64, True), (self.status_slow, 8, False)):
            if not m.is_extended_frame or m.length != length or bool(m.is_fd) != fd:
                raise ValueError(f"{dbc_path}: {m.name} is not an extended {'FD' if fd else 'classic'} "
                                 f"frame of {length} bytes")
        self._check_layout()

    def _check_layout(self) -> None:
        """autosar-e2e's profile 1 header (CRC in byte 0, counter in byte 1's low nibble, data ID
        nibble in its high nibble) must be where the DBC puts Chk, AliveCnt and DataIdNib."""
        raw = self.demand.encode({"Chk": 0xA5, "AliveCnt": 0x6, "DataIdNib": 0x9, "BoardMode": 0,
                                  "TqDemAxisA": 0.0, "TqDemAxisB": 0.0}, scaling=True, strict=True)
        if raw[0] != 0xA5 or raw[1] != 0x96:
            raise ValueError(f"ACT_DEMAND's E2E header is not profile 1's: {raw[:2].hex()}")
        raw = self.feedback.encode(dict({s.name: 0 for s in self.feedback.signals}, Chk=0x5A, AliveCnt=0x3),
                                   scaling=True, strict=True)
        if raw[0] != 0x5A or raw[1] & 0x0F != 0x3:
            raise ValueError(f"ACT_FEEDBACK's E2E header is not profile 1's: {raw[:2].hex()}")

    # -- ACT_DEMAND -------------------------------------------------------------------------
    def demand_bytes(self, torque_a_n_m: float, torque_b_n_m: float, counter: int, *,
                     board_mode: int = BOARD_MODE_RUN, data_id: int = DEMAND_DATA_ID, crc_xor: int = 0) -> bytes:
        """An ACT_DEMAND payload protected with `data_id` (nibble mode: its high byte's low nibble
        goes into DataIdNib), alive counter `counter` (0..15; 15 is out of the DBC's range and
        invalid, but encodable for tests); `crc_xor` != 0 corrupts the CRC afterwards."""
        if not 0 <= counter <= 15:
            raise ValueError(f"counter {counter}: a 4-bit field")
        values = {"Chk": 0, "AliveCnt": counter, "DataIdNib": (data_id >> 8) & 0x0F, "BoardMode": board_mode,
                  "TqDemAxisA": torque_a_n_m, "TqDemAxisB": torque_b_n_m}
        data = bytearray(self.demand.encode(values, scaling=True, strict=counter < COUNTER_MODULUS))
        p01.e2e_p01_protect(data, data_id, data_id_mode=p01.E2E_P01_DATAID_NIBBLE, increment_counter=False)
        data[0] ^= crc_xor & 0xFF
        return bytes(data)

    def demand_e2e_ok(self, data: bytes) -> bool:
        """CRC and data-ID nibble of an ACT_DEMAND right, whatever the counter: the frame is
        unchanged by autosar-e2e's protect (which writes the nibble and the CRC). For counters
        0..14 that is its check's verdict too; its check also fails counter 15, whose CRC the
        contract still tells apart (right CRC: bad_counter, wrong: bad_crc)."""
        if len(data) != self.demand.length:
            return False
        sealed = bytearray(data)
        p01.e2e_p01_protect(sealed, DEMAND_DATA_ID, data_id_mode=p01.E2E_P01_DATAID_NIBBLE, increment_counter=False)
        ok = bytes(sealed) == bytes(data)
        if data[1] & 0x0F != INVALID_COUNTER:
            check = p01.e2e_p01_check(bytearray(data), DEMAND_DATA_ID, data_id_mode=p01.E2E_P01_DATAID_NIBBLE)
            if check != ok:
                raise RuntimeError(f"autosar-e2e's protect and check disagree on {bytes(data).hex()}")
        return ok

    def decode_demand(self, data: bytes) -> Dict[str, float]:
        return dict(self.demand.decode(bytes(data), decode_choices=False, scaling=True))

    # -- ACT_FEEDBACK / ACT_STATUS_SLOW -----------------------------------------------------
    def feedback_e2e_ok(self, data: bytes) -> bool:
        return len(data) == self.feedback.length and p01.e2e_p01_check(
            bytearray(data), FEEDBACK_DATA_ID, data_id_mode=p01.E2E_P01_DATAID_BOTH)

    def decode(self, arbitration_id: int, data: bytes) -> Dict[str, float]:
        return dict(self.db.get_message_by_frame_id(arbitration_id).decode(bytes(data), decode_choices=False,
                                                                          scaling=True))

    @staticmethod
    def axis(signals: Mapping[str, float], axis: str) -> AxisFeedback:
        """One axis of a decoded ACT_FEEDBACK, back to SI: counts -> rad, rpm -> rad/s, µm -> m,
        mm/s -> m/s."""
        counts = int(signals[f"Resolver{axis}"])
        return AxisFeedback(
            resolver_counts=counts,
            resolver_rad=counts_to_rad(counts),
            speed_rad_s=rpm_to_rad_s(signals[f"Speed{axis}"]),
            stroke_m=signals[f"Stroke{axis}"] * 1e-6,
            stroke_rate_m_s=signals[f"StrokeRate{axis}"] * 1e-3,
            phase_currents_a=tuple(float(signals[f"PhaseCurrent{axis}{i}"]) for i in (1, 2, 3)),
            load_n=float(signals[f"Load{axis}"]),
            torque_n_m=float(signals[f"Torque{axis}"]),
        )


@dataclass(frozen=True)
class AcmeFrame:
    """A frame to put on the bus as is."""
    arbitration_id: int
    data: bytes
    is_extended: bool = True
    is_fd: bool = True
    bitrate_switch: bool = True
    note: str = ""


@dataclass
class Sent:
    index: int
    cycle: int  # demand: the cycle it starts; injected: the last cycle completed before it
    kind: str  # "demand" or "inject"
    frame: AcmeFrame
    counter: Optional[int]  # where ACT_DEMAND's AliveCnt is (byte 1's low nibble), whatever the frame
    torques: Optional[Tuple[float, float]] = None  # demand: as encoded (decoded back)


@dataclass
class Received:
    index: int  # arrival order
    after_demand: int  # cycle of the last demand sent before it arrived (-1: none)
    after_feedback: int  # SimCycle of the last ACT_FEEDBACK received before it (-1: none)
    arbitration_id: int
    is_extended: bool
    is_fd: bool
    bitrate_switch: bool
    data: bytes
    name: Optional[str] = None
    signals: Optional[Dict[str, float]] = None
    e2e_error: Optional[str] = None


class AcmeRxModel:
    """What the simulator must count for the frames it receives with the ACME mapping, as the
    contract says: the DBC's rx messages are those the board sends (ACT_DEMAND, extended ID);
    any other (ID, format) is unknown, including a standard frame with the same number and the
    simulator's own tx messages; a known ID with the wrong length is bad_dlc; then E2E: CRC or
    data-ID nibble wrong -> bad_crc, counter 15 -> bad_counter (changes nothing), else the
    alive-counter rule (accepted on a step of 1..=max_jump; a repeat is rejected, a jump beyond
    is rejected and resynchronises). An accepted ACT_DEMAND is the sync frame: it counts as
    `sync` and `demand_accepted` and starts a cycle."""

    def __init__(self, codec: AcmeCodec, max_counter_jump: int = 2):
        from .contract import RX_COUNTERS

        self.codec = codec
        self.counts: Dict[str, int] = {k: 0 for k in RX_COUNTERS}
        self._receiver = ContractReceiver(COUNTER_MODULUS, max_delta=max_counter_jump)
        self.rx_ids = {(m.frame_id, bool(m.is_extended_frame)): m for m in codec.db.messages
                       if "BOARD" in (m.senders or ())}
        self.kinds: List[str] = []

    def feed(self, arbitration_id: int, data: bytes, is_extended: bool) -> str:
        self.counts["frames"] += 1
        msg = self.rx_ids.get((arbitration_id, bool(is_extended)))
        if msg is None:
            kind = "unknown_id"
        elif len(data) != msg.length:
            kind = "bad_dlc"
        else:
            crc_ok = self.codec.demand_e2e_ok(data)
            counter = int(self.codec.decode_demand(data)["AliveCnt"])
            if crc_ok and counter == INVALID_COUNTER:
                kind = "bad_counter"
            else:
                verdict = self._receiver.check(crc_ok, counter)
                kind = "demand_accepted" if verdict == "accepted" else verdict
        if kind == "demand_accepted":
            self.counts["sync"] += 1
        self.counts[kind] += 1
        self.kinds.append(kind)
        return kind


class AcmeBoard:
    """The dual-axis board on the bus (python-can FD socket). Use as a context manager."""

    def __init__(self, iface: str, designs: Sequence[BoardDesign], *, dbc_path=ACME_DBC,
                 cycle_timeout: float = 10.0, interface: str = "socketcan"):
        if len(designs) != 2:
            raise ValueError("one BoardDesign per axis (A = EMA1, B = EMA2)")
        self.iface = iface
        self.interface = interface
        self.codec = AcmeCodec(dbc_path)
        self.designs = tuple(designs)
        self.cycle_timeout = cycle_timeout
        self.next_counter = 0  # AliveCnt of the next valid demand
        self.last_counter: Optional[int] = None  # AliveCnt of the last valid demand sent
        self.cycle = -1  # last cycle started (demands sent - 1)
        self.last_feedback_cycle = -1
        self.feedback_axes: Optional[Tuple[AxisFeedback, AxisFeedback]] = None
        self.sent: List[Sent] = []
        self.received: List[Received] = []
        self.feedback: Dict[int, Received] = {}  # cycle -> its ACT_FEEDBACK
        self.anomalies: List[str] = []
        self.e2e_errors: List[str] = []
        self._last_fb_counter: Optional[int] = None
        self.bus: Optional[can.BusABC] = None

    # -- bus ---------------------------------------------------------------------------------
    def open(self) -> "AcmeBoard":
        if self.bus is None:
            self.bus = can.Bus(interface=self.interface, channel=self.iface, fd=True, receive_own_messages=False)
        return self

    def close(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def __enter__(self) -> "AcmeBoard":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _send(self, cycle: int, kind: str, frame: AcmeFrame, torques=None) -> Sent:
        assert self.bus is not None, "bus not open"
        msg = can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=frame.is_extended,
                          is_fd=frame.is_fd, bitrate_switch=frame.bitrate_switch and frame.is_fd)
        self.bus.send(msg, timeout=1.0)
        counter = frame.data[1] & 0x0F if len(frame.data) >= 2 else None
        rec = Sent(len(self.sent), cycle, kind, frame, counter, torques)
        self.sent.append(rec)
        return rec

    # -- receiving ---------------------------------------------------------------------------
    def _record(self, msg: can.Message) -> Received:
        data = bytes(msg.data)
        rec = Received(len(self.received), self.cycle, self.last_feedback_cycle, msg.arbitration_id,
                       bool(msg.is_extended_id), bool(msg.is_fd), bool(msg.bitrate_switch), data)
        self.received.append(rec)
        where = (f"rx #{rec.index} (after demand {self.cycle}) id=0x{msg.arbitration_id:X}"
                 f"{'' if msg.is_extended_id else ' (standard)'} {'FD' if msg.is_fd else 'classic'} "
                 f"data={data.hex()}")
        if msg.is_error_frame or msg.is_remote_frame:
            self.anomalies.append(f"{where}: error or remote frame")
            return rec
        if not msg.is_extended_id or msg.arbitration_id not in (FEEDBACK_ID, STATUS_SLOW_ID):
            self.anomalies.append(f"{where}: not a message the simulator sends in the ACME DBC")
            return rec
        m = self.codec.db.get_message_by_frame_id(msg.arbitration_id)
        rec.name = m.name
        if len(data) != m.length:
            self.anomalies.append(f"{where}: {m.name} with {len(data)} bytes, DBC says {m.length}")
            return rec
        if bool(msg.is_fd) != bool(m.is_fd):
            self.anomalies.append(f"{where}: {m.name} is {'an FD' if m.is_fd else 'a classic'} frame in the DBC")
        if msg.arbitration_id == FEEDBACK_ID and not msg.bitrate_switch:
            self.anomalies.append(f"{where}: ACT_FEEDBACK without the bit-rate switch (DBC: CANFD_BRS 1)")
        rec.signals = self.codec.decode(msg.arbitration_id, data)
        if msg.arbitration_id == FEEDBACK_ID:
            problems = []
            if not self.codec.feedback_e2e_ok(data):
                problems.append("autosar-e2e P01 check (data ID 0x2B6, both) failed")
            counter = int(rec.signals["AliveCnt"])
            if counter == INVALID_COUNTER:
                problems.append("alive counter 15 (invalid in profile 1)")
            elif self._last_fb_counter is not None and counter != (self._last_fb_counter + 1) % COUNTER_MODULUS:
                problems.append(f"alive counter {counter} after {self._last_fb_counter}")
            self._last_fb_counter = counter
            if problems:
                rec.e2e_error = "; ".join(problems)
                self.e2e_errors.append(f"{where}: {rec.e2e_error}")
        return rec

    def _listen(self, seconds: float, why: str) -> None:
        """Receive for `seconds`; an ACT_FEEDBACK arriving now is an anomaly (no cycle was asked
        for); a late ACT_STATUS_SLOW of the cycle just completed is not."""
        end = time.monotonic() + seconds
        while True:
            msg = self.bus.recv(timeout=max(0.0, end - time.monotonic()))
            if msg is None:
                return
            rec = self._record(msg)
            if rec.arbitration_id != STATUS_SLOW_ID or not rec.is_extended:
                self.anomalies.append(f"rx #{rec.index} id=0x{rec.arbitration_id:X} arrived {why}")
                if rec.name == "ACT_FEEDBACK" and rec.signals is not None:
                    self.last_feedback_cycle = int(rec.signals["SimCycle"])

    # -- the board ---------------------------------------------------------------------------
    def torques(self, stroke_refs_m: Tuple[float, float]) -> Tuple[float, float]:
        """Both cascades on the last feedback (0 N·m before the first)."""
        if self.feedback_axes is None:
            return 0.0, 0.0
        return tuple(d.torque(ref, fb.stroke_m, fb.speed_rad_s)
                     for d, ref, fb in zip(self.designs, stroke_refs_m, self.feedback_axes))

    def step(self, k: int, stroke_refs_m: Tuple[float, float]) -> Received:
        """Cycle k: send ACT_DEMAND (which starts it) and wait for its ACT_FEEDBACK."""
        if k != self.cycle + 1:
            raise ValueError(f"cycle {k} after {self.cycle}")
        ta, tb = self.torques(stroke_refs_m)
        data = self.codec.demand_bytes(ta, tb, self.next_counter)
        dec = self.codec.decode_demand(data)
        self._send(k, "demand", AcmeFrame(DEMAND_ID, data, note=f"demand {ta:.4f} {tb:.4f} N.m"),
                   torques=(dec["TqDemAxisA"], dec["TqDemAxisB"]))
        self.last_counter = self.next_counter
        self.next_counter = (self.next_counter + 1) % COUNTER_MODULUS
        self.cycle = k
        deadline = time.monotonic() + self.cycle_timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                last = [(s.kind, hex(s.frame.arbitration_id), s.frame.data.hex(), s.frame.note) for s in self.sent[-4:]]
                raise AcmeError(
                    f"no ACT_FEEDBACK with SimCycle={k} within {self.cycle_timeout} s after the ACT_DEMAND of "
                    f"cycle {k} (AliveCnt {self.last_counter}, data {data.hex()}) on {self.iface}; "
                    f"last frames sent: {last}")
            msg = self.bus.recv(timeout=remaining)
            if msg is None:
                continue
            rec = self._record(msg)
            if rec.name != "ACT_FEEDBACK" or rec.signals is None:
                continue
            sim_cycle = int(rec.signals["SimCycle"])
            self.last_feedback_cycle = sim_cycle
            if sim_cycle != k:
                self.anomalies.append(f"rx #{rec.index}: ACT_FEEDBACK SimCycle={sim_cycle} while waiting for {k}")
                continue
            if k in self.feedback:
                self.anomalies.append(f"rx #{rec.index}: a second ACT_FEEDBACK of cycle {k}")
            self.feedback[k] = rec
            self.feedback_axes = (self.codec.axis(rec.signals, "A"), self.codec.axis(rec.signals, "B"))
            return rec

    def inject(self, frames: Sequence[AcmeFrame], quiet_s: float = 0.05) -> None:
        """Frames between cycles (after cycle `self.cycle`'s feedback, before the next demand);
        then listen `quiet_s`: none of them may start a cycle."""
        for f in frames:
            self._send(self.cycle, "inject", f)
        if quiet_s > 0:
            self._listen(quiet_s, f"after injected frames, before the demand of cycle {self.cycle + 1}")

    # -- building frames for tests -----------------------------------------------------------
    def demand_frame(self, counter: int, torques=(0.0, 0.0), note: str = "", **kw) -> AcmeFrame:
        """An ACT_DEMAND-shaped frame with the given counter (see `AcmeCodec.demand_bytes`)."""
        return AcmeFrame(DEMAND_ID, self.codec.demand_bytes(torques[0], torques[1], counter, **kw), note=note)

    def problems(self) -> List[str]:
        return self.e2e_errors + self.anomalies


@dataclass
class AcmeRun(RunFiles):
    board: AcmeBoard
    sim: SimResult
    outdir: Path
    cycles: int
    period_s: float
    iface: str

    @cached_property
    def expected_rx(self) -> AcmeRxModel:
        model = AcmeRxModel(self.board.codec)
        for s in self.board.sent:
            model.feed(s.frame.arbitration_id, s.frame.data, s.frame.is_extended)
        return model


def load_plants(config_path=ACME_CONFIG, **design_kw) -> Tuple[StrokeAxisPlant, StrokeAxisPlant]:
    """Both axes' first-order plants (and board designs) from a run config."""
    with open(config_path, "rb") as f:
        config = tomllib.load(f)
    return StrokeAxisPlant.from_config(config, 0, **design_kw), StrokeAxisPlant.from_config(config, 1, **design_kw)


Injection = Callable[[AcmeBoard], Sequence[AcmeFrame]]


def run_acme_session(binary, iface: str, config_path, period_s: float, outdir, cycles: int,
                     designs: Sequence[BoardDesign], stroke_refs: Callable[[int], Tuple[float, float]],
                     injections: Optional[Mapping[int, Injection]] = None, *, dbc_path=ACME_DBC,
                     quiet_s: float = 0.05, cycle_timeout: float = 10.0, exit_timeout: float = 60.0) -> AcmeRun:
    """A stepped run of the simulator with `config_path` (an ACME mapping) on `iface` (MTU 72),
    the board closing both axes' loops for `stroke_refs(k)` = (A, B) in m. `injections[k]`
    builds frames from the board's state, sent after cycle k's feedback (before demand k+1)."""
    injections = injections or {}
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    board = AcmeBoard(iface, designs, dbc_path=dbc_path, cycle_timeout=cycle_timeout)
    with board, SimProcess(binary, iface, cycles=cycles, period_s=period_s, outdir=outdir,
                           config=config_path) as sim:
        sim.start()
        try:
            for k in range(cycles):
                board.step(k, stroke_refs(k))
                if k in injections:
                    board.inject(injections[k](board), quiet_s)
        except Exception as e:
            sim.kill()
            seen = "\n  ".join(board.problems()[-10:]) or "none"
            raise AssertionError(f"ACME lockstep session failed after {len(board.feedback)} cycles: {e}\n"
                                 f"problems seen before (last 10):\n  {seen}\n{sim.output_so_far()}") from e
        result = sim.wait(exit_timeout)
    return AcmeRun(board, result, outdir, cycles, period_s, iface)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tvc_peer.acme_board", description=__doc__.split("\n\n")[0])
    ap.add_argument("--iface", default="vcan0", help="CAN FD interface, MTU 72 (default vcan0)")
    ap.add_argument("--cycles", type=int, required=True, help="number of cycles (demands) to run")
    ap.add_argument("--config", default=str(ACME_CONFIG), help="the run config (for the board's gains)")
    ap.add_argument("--step-a-mm", type=float, default=5.0, help="axis A (EMA1) stroke step, mm")
    ap.add_argument("--step-b-mm", type=float, default=0.0, help="axis B (EMA2) stroke step, mm")
    ap.add_argument("--step-at", type=int, default=50, help="first cycle of the steps")
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for each ACT_FEEDBACK")
    args = ap.parse_args(argv)

    plants = load_plants(args.config)
    board = AcmeBoard(args.iface, [p.design for p in plants], cycle_timeout=args.timeout)
    refs = (args.step_a_mm * 1e-3, args.step_b_mm * 1e-3)
    try:
        with board:
            for k in range(args.cycles):
                board.step(k, refs if k >= args.step_at else (0.0, 0.0))
    except AcmeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: cannot use CAN interface {args.iface!r}: {e} (an FD one: "
              f"sudo vcan-setup/vcan-up.sh --fd {args.iface})", file=sys.stderr)
        return 2
    last = board.feedback_axes
    if last is not None:
        print(f"after {len(board.feedback)} cycles: stroke A {last[0].stroke_m * 1e3:.3f} mm, "
              f"B {last[1].stroke_m * 1e3:.3f} mm")
    for p in board.problems()[:20]:
        print(f"problem: {p}", file=sys.stderr)
    return 1 if board.problems() else 0


if __name__ == "__main__":
    sys.exit(main())

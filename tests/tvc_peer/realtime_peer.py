"""A flight-computer peer for the simulator's realtime clock (python-can on SocketCAN).

Under the realtime clock nothing steps the simulator: it runs on its own absolute deadlines,
and the peer only talks to it. `RealtimePeer` is one thread that

- sends `TVC_CMD` every `cmd_period_s` of wall time with the command in force (`command`),
  sealed with the next alive counter and the CRC (tvc_peer.e2e). The counter is used only by a
  frame the kernel took (`sent`): a send refused (the link is down) leaves it for the next frame;
- records every frame the simulator sends, raw, in arrival order (decoding comes later: the VM
  is slow), and follows `TVC_STATE.SimCycle` (unwrapped past 65535) as it goes;
- records its own commands as the kernel hands them back (CAN_RAW_RECV_OWN_MSGS), in the same
  order: a frame comes back only if it was delivered to the sockets on the interface, the
  simulator's among them. A send the kernel accepts is not always delivered: while
  `ip link set down` runs there is a window in which sends succeed and the kernel drops the
  frames (its receive backlog refuses a device that is going down; /proc/net/softnet_stat,
  second column). The echo tells those apart: the contract model (tvc_peer.contract) fed with
  `delivered_commands()` gives the simulator's receive counters exactly;

Errors of the peer's own socket (the kernel's ENETDOWN when the link goes down, sends refused
while it is down) are recorded, not raised. The receive buffer is raised (SO_RCVBUFFORCE, as
root in the VM) so a peer that lags the simulator loses nothing; `kernel_drops()` says whether
it did.

Wall time decides only when commands go out; what a test asserts comes from the frames.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import can
import cantools

from .contract import sim_sent_ids
from .e2e import CounterSender, E2EProfile, seal
from .fc_emulator import DEFAULT_DBC, TVC_CMD_ID, TVC_STATE_ID

SIM_CYCLE_MODULUS = 1 << 16


@dataclass(frozen=True)
class Rx:
    """One frame from the bus, as it arrived: the simulator's, or the peer's own (see `own`)."""

    index: int
    t_mono: float
    arbitration_id: int
    data: bytes
    own: bool = False  # one of the peer's own frames, back from the kernel: it was delivered


@dataclass(frozen=True)
class SentCmd:
    """A TVC_CMD the kernel accepted."""

    t_mono: float
    counter: int
    pitch_deg: float
    yaw_deg: float
    data: bytes


@dataclass(frozen=True)
class PeerError:
    t_mono: float
    op: str  # "send" or "recv"
    errno: Optional[int]
    text: str


def unwrap_sim_cycles(raw: Iterable[int], modulus: int = SIM_CYCLE_MODULUS) -> List[int]:
    """SimCycle values (cycle index mod 65536) in arrival order -> cycle indices, assuming each
    step forward is less than `modulus` (a gap shorter than 65536 cycles) and the first is < modulus."""
    out: List[int] = []
    for value in raw:
        if not out:
            out.append(value)
            continue
        out.append(out[-1] + (value - out[-1]) % modulus)
    return out


def softnet_dropped() -> int:
    """Frames the kernel's per-CPU receive backlogs dropped since boot, all CPUs
    (/proc/net/softnet_stat, second column, hex)."""
    with open("/proc/net/softnet_stat") as f:
        return sum(int(line.split()[1], 16) for line in f if line.strip())


def socket_kernel_drops(sock: socket.socket) -> int:
    """The socket's kernel drop counter (frames refused because its receive queue was full),
    from SO_MEMINFO (SK_MEMINFO_DROPS, the 9th u32); -1 when it cannot be read."""
    SO_MEMINFO = 55
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, 9 * 4)
    except OSError:
        return -1
    if len(raw) < 9 * 4:
        return -1
    return int.from_bytes(raw[8 * 4:9 * 4], "little")


class RealtimePeer:
    """Commanding, recording peer for realtime runs. Open it (context manager) BEFORE the
    simulator starts, so its socket hears the simulator's first frame; `start()` it after the
    simulator's ready line (nothing may be sent before it)."""

    def __init__(self, iface: str, dbc_path=DEFAULT_DBC, *, cmd_period_s: float = 0.005,
                 rcvbuf_bytes: int = 32 << 20):
        self.iface = iface
        self.db = cantools.database.load_file(str(dbc_path))
        self.cmd_msg = self.db.get_message_by_frame_id(TVC_CMD_ID)
        self.cmd_e2e = E2EProfile.from_message(self.cmd_msg)
        self.cmd_counter = CounterSender(self.cmd_e2e.counter_modulus)
        state = self.db.get_message_by_frame_id(TVC_STATE_ID)
        sim_cycle = state.get_signal_by_name("SimCycle")
        assert sim_cycle.byte_order == "little_endian" and sim_cycle.start % 8 == 0 and sim_cycle.length == 16
        self._cycle_byte = sim_cycle.start // 8
        self.cmd_period_s = cmd_period_s
        self.rcvbuf_bytes = rcvbuf_bytes
        self.command: Tuple[float, float] = (0.0, 0.0)  # set by the test; read by the thread
        self.received: List[Rx] = []
        self.sent: List[SentCmd] = []
        self.errors: List[PeerError] = []
        self.last_cycle: Optional[int] = None  # newest TVC_STATE's cycle index (unwrapped)
        self.states_seen = 0  # TVC_STATE frames received so far
        self.cycle_jumps: List[Tuple[int, int]] = []  # (previous, next) cycle where next != previous + 1
        self.commanding = True  # False: the thread sends nothing (set by the test)
        self.bus: Optional[can.BusABC] = None
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._failure: Optional[BaseException] = None

    # -- bus ---------------------------------------------------------------------------
    def open(self) -> "RealtimePeer":
        if self.bus is None:
            bus = can.Bus(interface="socketcan", channel=self.iface, receive_own_messages=True)
            try:
                bus.set_filters([{"can_id": i, "can_mask": 0x7FF, "extended": False}
                                 for i in sorted(sim_sent_ids(self.db) | {TVC_CMD_ID})])
                bus.socket.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), self.rcvbuf_bytes)
            except BaseException:
                bus.shutdown()
                raise
            self.bus = bus
        return self

    def close(self) -> None:
        self.stop()
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def __enter__(self) -> "RealtimePeer":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def delivered_commands(self) -> List[Rx]:
        """The peer's commands as delivered on the bus (its own frames back), in order."""
        return [r for r in self.received if r.own]

    def sim_frames(self) -> List[Rx]:
        """The simulator's frames, in arrival order."""
        return [r for r in self.received if not r.own]

    def kernel_drops(self) -> int:
        assert self.bus is not None
        return socket_kernel_drops(self.bus.socket)

    # -- the thread --------------------------------------------------------------------
    def start(self) -> None:
        assert self.bus is not None, "open() the peer before the simulator starts"
        self._thread = threading.Thread(target=self._run, name="realtime-peer", daemon=True)
        self._thread.start()

    def stop(self, drain_s: float = 0.5) -> None:
        """End the thread, then read what is still queued until `drain_s` passes quietly."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=30)
            self._thread = None
            while self._receive(drain_s):
                pass
        if self._failure is not None:
            failure, self._failure = self._failure, None
            raise RuntimeError(f"the peer's thread failed: {failure!r}") from failure

    def _run(self) -> None:
        try:
            next_cmd = time.monotonic()
            while not self._stop.is_set():
                now = time.monotonic()
                if self.commanding and now >= next_cmd:
                    self._send_cmd()
                    next_cmd += self.cmd_period_s
                    if next_cmd < now:  # after a stall: the next period from now, no burst
                        next_cmd = now + self.cmd_period_s
                wait = min(max(0.0, next_cmd - time.monotonic()), 0.01) if self.commanding else 0.01
                self._receive(wait)
        except BaseException as e:  # shown by stop()
            self._failure = e

    def _send_cmd(self) -> None:
        pitch, yaw = self.command
        counter = self.cmd_counter.next
        data = seal(self.cmd_msg, {"PitchCmd": pitch, "YawCmd": yaw}, counter)
        msg = can.Message(arbitration_id=TVC_CMD_ID, data=data, is_extended_id=False)
        try:
            self.bus.send(msg, timeout=0)
        except can.CanError as e:
            self.errors.append(PeerError(time.monotonic(), "send", getattr(e, "error_code", None), str(e)))
            return
        self.cmd_counter.take()
        self.sent.append(SentCmd(time.monotonic(), counter, pitch, yaw, bytes(data)))

    def _receive(self, timeout: float) -> bool:
        """Read one frame (waiting up to `timeout`); False when none came."""
        try:
            msg = self.bus.recv(timeout=timeout)
        except can.CanError as e:
            self.errors.append(PeerError(time.monotonic(), "recv", getattr(e, "error_code", None), str(e)))
            return True
        if msg is None:
            return False
        data = bytes(msg.data)
        # python-can's is_rx says "created on this host" (MSG_DONTROUTE), true of the simulator's
        # frames too; the peer's own frames are the commands (the simulator sends none).
        own = msg.arbitration_id == TVC_CMD_ID
        self.received.append(Rx(len(self.received), time.monotonic(), msg.arbitration_id, data, own))
        if own:
            return True
        if msg.arbitration_id == TVC_STATE_ID and len(data) >= self._cycle_byte + 2:
            raw = int.from_bytes(data[self._cycle_byte:self._cycle_byte + 2], "little")
            last = self.last_cycle
            self.last_cycle = raw if last is None else last + (raw - last) % SIM_CYCLE_MODULUS
            if last is not None and self.last_cycle != last + 1:
                self.cycle_jumps.append((last, self.last_cycle))
            self.states_seen += 1
        return True

    # -- waiting (test thread) -----------------------------------------------------------
    def wait_until(self, condition: Callable[[], bool], timeout: float, what: str,
                   alive: Optional[Callable[[], bool]] = None) -> None:
        """Poll `condition` until it holds; AssertionError after `timeout` s or when `alive()`
        (e.g. the simulator process still running) turns false first."""
        deadline = time.monotonic() + timeout
        while not condition():
            if self._failure is not None:
                raise RuntimeError(f"the peer's thread failed while waiting for {what}: {self._failure!r}")
            if alive is not None and not alive():
                raise AssertionError(f"the simulator ended while waiting for {what}; peer saw "
                                     f"{self.states_seen} TVC_STATEs, last cycle {self.last_cycle}")
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout} s; peer saw {self.states_seen} "
                                     f"TVC_STATEs, last cycle {self.last_cycle}")
            time.sleep(0.01)

    # -- results -------------------------------------------------------------------------
    def decoded(self, frames: Optional[Sequence[Rx]] = None) -> List[Tuple[Rx, str, Dict[str, float]]]:
        """(frame, message name, physical signals) of each received frame."""
        out = []
        for rx in self.received if frames is None else frames:
            m = self.db.get_message_by_frame_id(rx.arbitration_id)
            out.append((rx, m.name, dict(m.decode(rx.data, decode_choices=False, scaling=True))))
        return out

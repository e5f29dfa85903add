"""Helpers of the C-speed flood test (tests/test_fuzz_flood_cangen.py): the two candump-format
logs (can-utils' `candump -L` recorder and the simulator's own `can.log`), the interface's
kernel counters, a send-only commanding peer, and the recorder process.

A frame is compared by its log token, the text after the interface name: `123#11AA` (classic),
`1ABCDEF0##1DATA` (CAN FD; the flags digit reduced to the bit-rate switch, 1 or 0, as the
simulator writes it: candump also shows the error state indicator and the FD flag, which the
simulator's log does not keep), `123#R...` (remote). The VM is slow and a flood logs hundreds
of thousands of frames, so logs are read with whole-text string operations (C speed) and a
frame is parsed (`frame_of`) only where the contract model needs it.
"""

from __future__ import annotations

import signal
import socket
import struct
import subprocess
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from .e2e import CounterSender, E2EProfile, seal
from .fc_emulator import TVC_CMD_ID


@dataclass
class CanLog:
    """A candump-format log: per frame, its timestamp text ``(s.us)`` and its token."""

    stamps: List[str]
    tokens: List[str]
    other_lines: List[str]  # e.g. candump's DROPCOUNT lines

    def time_of(self, i: int) -> float:
        return float(self.stamps[i][1:-1])


def read_can_log(path) -> CanLog:
    """Read a `candump -L` log (`(s.us) iface TOKEN` lines)."""
    text = Path(path).read_text()
    other: List[str] = []
    if "DROPCOUNT" in text:
        lines = text.splitlines()
        other = [line for line in lines if line.strip() and not line.startswith("(")]
        text = "".join(line + "\n" for line in lines if line.startswith("("))
    # FD flags digit (candump: FDF 4 | ESI 2 | BRS 1) -> BRS only; '#' never occurs in data.
    for shown, brs in (("##4", "##0"), ("##5", "##1"), ("##6", "##0"), ("##7", "##1"), ("##2", "##0"),
                       ("##3", "##1")):
        text = text.replace(shown, brs)
    fields = text.split()
    if len(fields) != 3 * text.count("\n"):
        raise ValueError(f"{path}: not a candump log (3 fields a line)")
    return CanLog(fields[0::3], fields[2::3], other)


def is_remote(token: str) -> bool:
    return "#R" in token


def frame_of(token: str) -> Tuple[int, bytes, bool]:
    """(arbitration_id, data, extended) of a data frame's token."""
    ident, _, rest = token.partition("#")
    if rest[:1] == "#":
        rest = rest[2:]
    return int(ident, 16), bytes.fromhex(rest), len(ident) == 8


def tx_tokens(tx_frames: Iterable[dict]) -> Counter:
    """The simulator's sent frames (tx_frames.jsonl rows; the reference protocol's frames are
    all classic) as a multiset of tokens."""
    return Counter(f"{t['id']:08X}#{t['data'].upper()}" if t["extended"] else f"{t['id']:03X}#{t['data'].upper()}"
                   for t in tx_frames)


def split_sent(tokens: Sequence[str], sent: Counter) -> Tuple[List[int], List[int], Counter]:
    """Indices of a log's frames that are not the simulator's own, indices of those that are,
    and what of `sent` was not found.

    The simulator's frames are matched by content against its tx_frames.jsonl, as a multiset,
    so the order in which they appear does not matter. A frame of another sender passes for the
    simulator's only if it has the same identifier and the same 8 bytes as one it sent (its
    frames are all 8 bytes, sealed with counter and CRC): a random frame does that with
    probability 2**-64 per frame it happens to share an identifier with.
    """
    left = Counter(sent)
    others: List[int] = []
    own: List[int] = []
    for i, tok in enumerate(tokens):
        if tok in left and left[tok] > 0:
            left[tok] -= 1
            own.append(i)
        else:
            others.append(i)
    return others, own, +left


@dataclass(frozen=True)
class IfaceStats:
    """The network interface's kernel counters (/sys/class/net/IFACE/statistics). On vcan every
    frame written to the interface is counted in tx_packets and, looped back to the sockets
    bound to it, in rx_packets; rx_dropped counts frames lost before any socket saw them (the
    per-CPU input backlog full)."""

    tx_packets: int
    rx_packets: int
    rx_dropped: int
    tx_dropped: int

    @classmethod
    def read(cls, iface: str) -> "IfaceStats":
        base = Path("/sys/class/net") / iface / "statistics"
        get = lambda name: int((base / name).read_text().strip())
        return cls(get("tx_packets"), get("rx_packets"), get("rx_dropped"), get("tx_dropped"))

    def __sub__(self, other: "IfaceStats") -> "IfaceStats":
        return IfaceStats(self.tx_packets - other.tx_packets, self.rx_packets - other.rx_packets,
                          self.rx_dropped - other.rx_dropped, self.tx_dropped - other.tx_dropped)


# Syscalls a process blocks in while it waits for input (x86_64): poll, select, pselect6, ppoll.
_WAIT_SYSCALLS = {"7", "23", "270", "271"}


def blocked_waiting_for_input(pid: int) -> bool:
    """The process sleeps in poll/select (from /proc/PID/syscall, root only): a reader doing
    that has read everything its socket had queued."""
    try:
        fields = Path(f"/proc/{pid}/syscall").read_text().split()
    except OSError:
        return False
    return bool(fields) and fields[0] in _WAIT_SYSCALLS


class CandumpRecorder:
    """can-utils' candump recording one interface in log format into a file, with a receive
    buffer raised far past the default (SO_RCVBUFFORCE; candump tries it first) and drop
    monitoring (-d: SO_RXQ_OVFL, a DROPCOUNT line whenever its socket lost frames)."""

    def __init__(self, candump: str, iface: str, path: Path, rcvbuf_bytes: int = 128 << 20):
        self.path = Path(path)
        self.args = [candump, "-L", "-d", "-r", str(rcvbuf_bytes), iface]
        self.proc: Optional[subprocess.Popen] = None
        self._out = None

    def start(self, receivers_before: int, iface: str, timeout: float = 10.0) -> None:
        """Start candump and wait until its socket is bound (one more receiver on `iface` in
        /proc/net/can/rcvlist_all than `receivers_before`)."""
        self._out = open(self.path, "w")
        self.proc = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=self._out, stderr=subprocess.PIPE)
        deadline = time.monotonic() + timeout
        while can_receivers(iface) <= receivers_before:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"candump did not bind to {iface}: exit {self.proc.poll()}, "
                                   f"{self.proc.stderr.read().decode(errors='replace') if self.proc.poll() is not None else ''}")
            time.sleep(0.02)

    def stop(self, timeout: float = 120.0) -> Tuple[int, str]:
        """Once the bus is quiet: wait until candump has read everything (it sleeps in select
        twice in a row, 0.2 s apart), then SIGINT (it flushes the file and exits)."""
        assert self.proc is not None
        deadline = time.monotonic() + timeout
        idle = 0
        while idle < 2:
            if self.proc.poll() is not None:
                break
            if time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"candump still reading {timeout} s after the bus went quiet")
            idle = idle + 1 if blocked_waiting_for_input(self.proc.pid) else 0
            time.sleep(0.2)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            rc = self.proc.wait(timeout=30)
        finally:
            self._out.close()
        return rc, self.proc.stderr.read().decode(errors="replace")

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        if self._out is not None and not self._out.closed:
            self._out.close()

    def __enter__(self) -> "CandumpRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.kill()


def can_receivers(iface: str) -> int:
    """How many receive filters are registered on `iface` (/proc/net/can/rcvlist_all): each
    bound raw socket with the default filter adds one."""
    try:
        text = Path("/proc/net/can/rcvlist_all").read_text()
    except OSError:
        return 0
    return sum(1 for line in text.splitlines() if line.split()[:1] == [iface])


@dataclass(frozen=True)
class SentCommand:
    t_mono: float
    token: str
    pitch_deg: float
    yaw_deg: float


class CommandPeer:
    """A send-only flight computer for the realtime clock: every `period_s` of wall time one
    TVC_CMD (next alive counter, right CRC) with the command `profile(t)` gives for the time
    since start. Its raw socket has no receive filter, so the flood costs it nothing; only
    frames the kernel took are recorded (a refused send is retried with the same counter)."""

    def __init__(self, iface: str, db, profile: Callable[[float], Tuple[float, float]], period_s: float):
        self.iface, self.profile, self.period_s = iface, profile, period_s
        self.msg = db.get_message_by_frame_id(TVC_CMD_ID)
        self.e2e = E2EProfile.from_message(self.msg)
        self.counter = CounterSender(self.e2e.counter_modulus)
        self.sent: List[SentCommand] = []
        self.send_errors: Dict[int, int] = {}
        self._payloads: Dict[Tuple[float, float, int], bytes] = {}
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._failure: Optional[BaseException] = None
        self.sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        self.sock.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, b"")  # receive nothing
        self.sock.bind((iface,))

    def _payload(self, pitch: float, yaw: float, counter: int) -> bytes:
        key = (pitch, yaw, counter)
        if key not in self._payloads:
            self._payloads[key] = seal(self.msg, {"PitchCmd": pitch, "YawCmd": yaw}, counter)
        return self._payloads[key]

    def _run(self) -> None:
        try:
            t0 = time.monotonic()
            next_at = t0
            while not self._stop.is_set():
                pitch, yaw = self.profile(time.monotonic() - t0)
                counter = self.counter.next
                data = self._payload(pitch, yaw, counter)
                frame = struct.pack("=IB3x8s", TVC_CMD_ID, len(data), data)
                try:
                    self.sock.send(frame)
                except OSError as e:  # ENOBUFS: the counter value is used by the next try
                    self.send_errors[e.errno] = self.send_errors.get(e.errno, 0) + 1
                    time.sleep(0.001)
                    continue
                self.counter.take()
                self.sent.append(SentCommand(time.monotonic(), f"{TVC_CMD_ID:03X}#{data.hex().upper()}", pitch, yaw))
                next_at += self.period_s
                delay = next_at - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_at = time.monotonic()  # late (the VM): no burst to catch up
        except BaseException as e:  # reported by stop()
            self._failure = e

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="command-peer", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        if self._failure is not None:
            raise self._failure

    def close(self) -> None:
        self._stop.set()
        self.sock.close()

    def __enter__(self) -> "CommandPeer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def runs_of(values: Sequence, key: Callable = lambda v: v) -> List[Tuple[int, int]]:
    """Maximal runs of equal key(values[i]): [(start, end_exclusive)]."""
    out: List[Tuple[int, int]] = []
    start = 0
    for i in range(1, len(values) + 1):
        if i == len(values) or key(values[i]) != key(values[start]):
            out.append((start, i))
            start = i
    return out

"""End-to-end protection of the bench protocol, written independently of the simulator.

From the protocol text (DBC comment and interface contract):

- CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, not reflected
  (check value over b"123456789" is 0x4B).
- CRC input: the 16-bit data ID (the CAN identifier's low 16 bits), low byte first, then
  every payload byte except the CRC's own byte, in increasing byte index.
- A message is protected when its DBC definition has an unsigned signal ``Counter`` and an
  8-bit, byte-aligned unsigned signal ``CRC``.
- Alive counter: +1 (mod 2**bits) per frame sent of that message.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

POLY = 0x1D
INIT = 0xFF
XOROUT = 0xFF


def _build_table(poly: int) -> tuple:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            if crc & 0x80:
                crc = ((crc << 1) ^ poly) & 0xFF
            else:
                crc = (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _build_table(POLY)


def crc8_sae_j1850(data: bytes, init: int = INIT, xorout: int = XOROUT) -> int:
    """CRC-8 SAE J1850 of `data` (table-driven)."""
    crc = init
    for byte in data:
        crc = _TABLE[crc ^ byte]
    return crc ^ xorout


def crc8_sae_j1850_bitwise(data: bytes, init: int = INIT, xorout: int = XOROUT) -> int:
    """The same CRC computed bit by bit (a second implementation, used to check the table)."""
    crc = init
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ xorout


class E2EDefinitionError(ValueError):
    """The DBC message does not carry a usable Counter/CRC pair."""


def _little_endian_field(signal) -> tuple[int, int]:
    if signal.byte_order != "little_endian":
        raise E2EDefinitionError(f"signal {signal.name}: only Intel (little-endian) layout is supported")
    return signal.start, signal.length


@dataclass(frozen=True)
class E2EProfile:
    """Where a message's counter and CRC live, derived from its cantools definition."""

    name: str
    frame_id: int
    length: int
    data_id: int
    crc_byte: int
    counter_start: int
    counter_bits: int

    @property
    def counter_modulus(self) -> int:
        return 1 << self.counter_bits

    @classmethod
    def from_message(cls, message) -> Optional["E2EProfile"]:
        """The profile of a cantools message, or None if it is not E2E-protected."""
        sigs = {s.name: s for s in message.signals}
        if "Counter" not in sigs or "CRC" not in sigs:
            return None
        counter, crc = sigs["Counter"], sigs["CRC"]
        if counter.is_signed or crc.is_signed:
            raise E2EDefinitionError(f"{message.name}: Counter and CRC must be unsigned")
        crc_start, crc_len = _little_endian_field(crc)
        if crc_len != 8 or crc_start % 8 != 0:
            raise E2EDefinitionError(f"{message.name}: CRC must be 8 bits, byte-aligned")
        c_start, c_len = _little_endian_field(counter)
        return cls(
            name=message.name,
            frame_id=message.frame_id,
            length=message.length,
            data_id=message.frame_id & 0xFFFF,
            crc_byte=crc_start // 8,
            counter_start=c_start,
            counter_bits=c_len,
        )

    def crc_input(self, data: bytes) -> bytes:
        """The bytes the CRC covers: data ID low byte, high byte, payload without the CRC byte."""
        head = bytes((self.data_id & 0xFF, (self.data_id >> 8) & 0xFF))
        return head + bytes(data[: self.crc_byte]) + bytes(data[self.crc_byte + 1:])

    def compute_crc(self, data: bytes) -> int:
        return crc8_sae_j1850(self.crc_input(data))

    def crc_of(self, data: bytes) -> int:
        """The CRC the frame carries."""
        return data[self.crc_byte]

    def crc_ok(self, data: bytes) -> bool:
        return len(data) == self.length and self.compute_crc(data) == data[self.crc_byte]

    def counter_of(self, data: bytes) -> int:
        raw = int.from_bytes(bytes(data).ljust(8, b"\0"), "little")
        return (raw >> self.counter_start) & (self.counter_modulus - 1)

    def with_counter(self, data: bytes, counter: int) -> bytearray:
        raw = int.from_bytes(bytes(data), "little")
        mask = (self.counter_modulus - 1) << self.counter_start
        raw = (raw & ~mask) | ((counter % self.counter_modulus) << self.counter_start)
        return bytearray(raw.to_bytes(len(data), "little"))

    def seal_bytes(self, data: bytes, counter: Optional[int] = None) -> bytes:
        """Write the counter (if given) and then the CRC into `data`."""
        buf = self.with_counter(data, counter) if counter is not None else bytearray(data)
        buf[self.crc_byte] = self.compute_crc(buf)
        return bytes(buf)


def seal(message, signals: Mapping[str, float], counter: int) -> bytes:
    """Encode `signals` of a cantools `message` with the given counter and a correct CRC."""
    profile = E2EProfile.from_message(message)
    if profile is None:
        raise E2EDefinitionError(f"{message.name} is not E2E-protected")
    values = dict(signals)
    values["Counter"] = counter % profile.counter_modulus
    values["CRC"] = 0
    data = message.encode(values, scaling=True, padding=False, strict=True)
    return profile.seal_bytes(data)


@dataclass(frozen=True)
class VerifyResult:
    crc_ok: bool
    expected_crc: int
    found_crc: int
    counter: int


def verify(message, data: bytes) -> VerifyResult:
    """Check the CRC of a received frame of a cantools `message`."""
    profile = E2EProfile.from_message(message)
    if profile is None:
        raise E2EDefinitionError(f"{message.name} is not E2E-protected")
    if len(data) != profile.length:
        raise E2EDefinitionError(f"{message.name}: {len(data)} bytes, DBC says {profile.length}")
    expected = profile.compute_crc(data)
    return VerifyResult(expected == data[profile.crc_byte], expected, data[profile.crc_byte],
                        profile.counter_of(data))


class CounterSender:
    """Send side: the next alive-counter value of one message."""

    def __init__(self, modulus: int = 16, start: int = 0):
        self.modulus = modulus
        self.next = start % modulus

    def take(self) -> int:
        value = self.next
        self.next = (self.next + 1) % self.modulus
        return value


class StrictCounterMonitor:
    """Receive side for frames of a lossless sender (the simulator on vcan):
    every frame after the first must advance the counter by exactly one."""

    def __init__(self, modulus: int = 16):
        self.modulus = modulus
        self.last: Optional[int] = None

    def check(self, counter: int) -> Optional[str]:
        """None when the counter is the expected one, else a description of the fault."""
        previous, self.last = self.last, counter
        if previous is None:
            return None
        expected = (previous + 1) % self.modulus
        if counter != expected:
            return f"counter {counter} after {previous} (expected {expected})"
        return None


class ContractReceiver:
    """The simulator's acceptance rule for a protected command, as the contract states it:
    accepted iff the CRC is right and the counter moved forward by 1..=max_delta (mod range)
    since the last frame accepted-or-resynchronised; a repeated counter is rejected and changes
    nothing; a jump beyond max_delta is rejected and resynchronises on the new value; the first
    frame with a right CRC is accepted with any counter."""

    def __init__(self, modulus: int = 16, max_delta: int = 2):
        self.modulus = modulus
        self.max_delta = max_delta
        self.last: Optional[int] = None

    def check(self, crc_ok: bool, counter: int) -> str:
        """'accepted', 'bad_crc' or 'bad_counter'."""
        if not crc_ok:
            return "bad_crc"
        if self.last is None:
            self.last = counter
            return "accepted"
        delta = (counter - self.last) % self.modulus
        if delta == 0:
            return "bad_counter"
        self.last = counter
        return "accepted" if delta <= self.max_delta else "bad_counter"

#!/usr/bin/env python3
"""Reference CRC-8/SAE-J1850 and E2E vectors for the can-protocol tests.

Independent of the Rust code: every CRC is computed twice, with the `crccheck`
package (crccheck.crc.Crc8SaeJ1850) and with a bit-serial definition written
here, and the two must agree. The TVC_CMD payload is encoded with cantools from
the shipped DBC. Run with the bench's Python venv, e.g.

    /tmp/pv/bin/python can-protocol/tests/data/gen_crc_vectors.py

and paste the printed Rust items into the tests (src/crc.rs, src/e2e.rs).
"""
import importlib.metadata
import pathlib

import cantools
from crccheck.crc import Crc8SaeJ1850

HERE = pathlib.Path(__file__).resolve().parent
DBC = HERE.parent.parent / "dbc" / "tvc_bench.dbc"


def crc8_bitwise(data: bytes) -> int:
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF, not reflected."""
    reg = 0xFF
    for b in data:
        reg ^= b
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


def crc8(data: bytes) -> int:
    a = Crc8SaeJ1850.calc(data)
    b = crc8_bitwise(data)
    assert a == b, (data, a, b)
    return a


def rust_bytes(data: bytes) -> str:
    return "&[" + ", ".join(f"0x{b:02X}" for b in data) + "]"


def main() -> None:
    print(f"// crccheck {importlib.metadata.version('crccheck')}, cantools {cantools.__version__}")
    assert crc8(b"123456789") == 0x4B
    vectors = [
        b"",
        b"\x00",
        b"\xFF",
        b"123456789",
        bytes(range(8)),
        b"\x00" * 8,
        b"\xFF" * 8,
        bytes([0xF2, 0x01, 0x83]),
        bytes(range(0, 256, 3)),
    ]
    print("const CRCCHECK_VECTORS: &[(&[u8], u8)] = &[")
    for v in vectors:
        print(f"    ({rust_bytes(v)}, 0x{crc8(v):02X}),")
    print("];")

    # One sealed TVC_CMD frame: PitchCmd 1.234 deg, YawCmd -0.5 deg, Counter 3.
    # CRC over data ID low byte, data ID high byte (0x100 -> 0x00, 0x01), then
    # payload bytes 0..=6 (everything but the CRC byte 7).
    db = cantools.database.load_file(str(DBC))
    msg = db.get_message_by_name("TVC_CMD")
    payload = bytearray(
        msg.encode({"PitchCmd": 1.234, "YawCmd": -0.5, "Counter": 3, "CRC": 0})
    )
    data_id = msg.frame_id & 0xFFFF
    crc = crc8(bytes([data_id & 0xFF, data_id >> 8]) + bytes(payload[:7]))
    payload[7] = crc
    print("// TVC_CMD PitchCmd=1.234 YawCmd=-0.5 Counter=3, sealed")
    print(f"const TVC_CMD_SEALED: [u8; 8] = {rust_bytes(bytes(payload))[1:]};")
    # The same bytes with the data ID fed high byte first, to show the order matters.
    wrong = crc8(bytes([data_id >> 8, data_id & 0xFF]) + bytes(payload[:7]))
    print(f"// (data ID high byte first would give 0x{wrong:02X})")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Generate cantools_vectors.rs: codec test vectors computed by cantools.

The Rust codec is checked against a third-party implementation: every expected
payload here is `db.encode_message(name, values)` and every expected value is
`db.decode_message(name, data)` of cantools (version printed in the output),
for the test DBC codec_test.dbc and for the shipped dbc/tvc_bench.dbc.
Regenerate with the bench's Python venv:

    .venv/bin/python can-protocol/tests/data/gen_cantools_vectors.py \
        > can-protocol/tests/data/cantools_vectors.rs

Chosen values avoid exact halves of a raw step: cantools rounds with Python's
round() (half to even), the Rust codec rounds half away from zero.
"""
import pathlib
import random

import cantools

HERE = pathlib.Path(__file__).resolve().parent
CODEC_DBC = HERE / "codec_test.dbc"
BENCH_DBC = HERE.parent.parent / "dbc" / "tvc_bench.dbc"
FLOAT_DBC = HERE / "float_test.dbc"

# IEEE float signals (SIG_VALTYPE_): values to encode, per message.
FLOATS = {
    "FLOATS": [
        dict(Single=3.14159, ScaledSingle=-1234.5678, Double=-12345.678901234567),
        dict(Single=-1.0e-30, ScaledSingle=10.0, Double=6.02214076e23),
        dict(Single=16777217.0, ScaledSingle=1.0e9, Double=0.1),
    ],
    "DOUBLE_MOTO": [
        dict(MotoDouble=-999.875),
        dict(MotoDouble=1.0 / 3.0),
    ],
}

# Physical values to encode, per message (several sets each).
PHYSICAL = {
    "INTEL_MIX": [
        dict(Flag=1, Tri=-3, Twelve=1234.26, Fourteen=-12.3449, Seventeen=9876.54, NegFactor=-1234.6),
        dict(Flag=0, Tri=3, Twelve=-100, Fourteen=81.91, Seventeen=13112.1, NegFactor=16394),
        dict(Flag=1, Tri=-4, Twelve=1947.5, Fourteen=-81.92, Seventeen=5, NegFactor=-16373.75),
    ],
    "MOTO_MIX": [
        dict(MFlag=1, MTri=-3, MTwelve=1234.26, MFourteen=-12.3449, MSeventeen=9876.54, MNegFactor=-1234.6),
        dict(MFlag=0, MTri=3, MTwelve=-100, MFourteen=81.91, MSeventeen=13112.1, MNegFactor=16394),
        dict(MFlag=1, MTri=-4, MTwelve=1947.5, MFourteen=-81.92, MSeventeen=5, MNegFactor=-16373.75),
    ],
    "EXT_MIX": [
        dict(Wide33=-4294967.296, Mid6=0, MotoTail24=16777215),
        dict(Wide33=1234567.8912, Mid6=42, MotoTail24=0xABCDEF),
        dict(Wide33=4294967.295, Mid6=63, MotoTail24=1),
    ],
    "FULL64_INTEL": [
        dict(U64=18446744073709549568),  # 2^64 - 2048, exact in f64
        dict(U64=9223372036854775808),  # 2^63
        dict(U64=1),
    ],
    "FULL64_MOTO": [
        dict(S64=-9223372036854775808),  # -2^63
        dict(S64=4611686018427388928),  # 2^62 + 1024
        dict(S64=-1),
    ],
    "BIG_FD": [
        dict(FdHead=5, FdIntel64=-4611686018427387904, FdMoto33=-536870914, FdMoto12=4095, FdTail=1),
        dict(FdHead=7, FdIntel64=1234.4, FdMoto33=100.4, FdMoto12=0xABC, FdTail=0xDEF),
        dict(FdHead=0, FdIntel64=-0.5, FdMoto33=536870909.875, FdMoto12=1, FdTail=4095),
    ],
    "TVC_CMD": [dict(PitchCmd=1.234, YawCmd=-7.9996, Counter=3, CRC=0)],
    "FAULT_CMD": [dict(FaultIndex=0, Active=1), dict(FaultIndex=255, Active=0), dict(FaultIndex=7, Active=1)],
    "EMA2_VOLTAGE": [dict(Vd=-1.23, Vq=327.67, Counter=4, CRC=0), dict(Vd=-327.68, Vq=0.01, Counter=0, CRC=0)],
    "EMA1_DEMAND": [dict(TorqueDemand=-12.345, Counter=5, CRC=0), dict(TorqueDemand=32.767, Counter=15, CRC=0)],
    "EMA2_FEEDBACK": [dict(ResolverAngle=6.28, MotorSpeed=-800.05, Stroke=-47.002, Counter=2, Trips=4, CRC=0),
                      dict(ResolverAngle=0.0, MotorSpeed=1638.35, Stroke=65.534, Counter=9, Trips=15, CRC=0)],
    "EMA1_PHASES": [dict(CurrentA=-102.4, CurrentB=51.2, CurrentC=51.2, Load=-18000, Counter=1, CRC=0),
                    dict(CurrentA=0.05, CurrentB=-0.1, CurrentC=0.05, Load=65534, Counter=0, CRC=0)],
    "TVC_STATE": [dict(Pitch=-32.768, Yaw=32.767, SimCycle=65535, Counter=15, Watchdog=1, CRC=255),
                  dict(Pitch=1.5, Yaw=-0.25, SimCycle=12, Counter=3, Watchdog=0, CRC=7)],
    "EMA1_STATUS": [
        dict(Stroke=-12.3449, StrokeRate=-512, MotorSpeed=1022, MotorTorque=-7.8, Force=-25600, Counter=9, CRC=0xA5),
        dict(Stroke=81.91, StrokeRate=511, MotorSpeed=-1024, MotorTorque=31.75, Force=25550, Counter=0, CRC=0),
    ],
    # Vehicle telemetry: both ends of every range, negative values, 21-bit fields across bytes.
    "VEH_IMU_RATE": [
        dict(RateX=0.12345678, RateY=-3.2768, RateZ=3.2767, Counter=5, CRC=0x3C),
        dict(RateX=-0.00004, RateY=0.00006, RateZ=-1.23456, Counter=15, CRC=0),
    ],
    "VEH_IMU_ACCEL": [
        dict(SpecForceX=9.80665, SpecForceY=-65.536, SpecForceZ=65.534, Counter=0, CRC=255),
        dict(SpecForceX=-0.0031, SpecForceY=30.0001, SpecForceZ=-12.3456, Counter=9, CRC=0x5A),
    ],
    "VEH_ATTITUDE": [
        dict(QuatW=0.9998476951563913, QuatX=0.0, QuatY=0.01745240643728351, QuatZ=-0.008726535498373935),
        dict(QuatW=-1.0, QuatX=0.999969482421875, QuatY=-0.5, QuatZ=0.7071067811865476),
        dict(QuatW=0.5, QuatX=-0.5, QuatY=0.5, QuatZ=-0.5),
    ],
    "VEH_NAV_POS": [
        dict(PosX=-10485.76, PosY=10485.75, PosZ=1234.567),
        dict(PosX=0.004, PosY=-0.016, PosZ=-9876.54321),
        dict(PosX=2.71828, PosY=-1.0, PosZ=0.0),
    ],
    "VEH_NAV_VEL": [
        dict(VelX=-1048.576, VelY=1048.575, VelZ=-0.0014),
        dict(VelX=123.4567, VelY=-987.6543, VelZ=0.0006),
    ],
    "VEH_ENGINE": [
        dict(GimbalPitch=-6.0, GimbalYaw=5.9996, Thrust=40000.4, PropellantMass=6553.5),
        dict(GimbalPitch=32.767, GimbalYaw=-32.768, Thrust=0, PropellantMass=0.04),
        dict(GimbalPitch=0.0011, GimbalYaw=-0.0004, Thrust=65535, PropellantMass=1234.56),
    ],
    "VEH_SLOSH": [
        dict(Tank1AngleY=-327.68, Tank1AngleZ=327.67, Tank2AngleY=1.234, Tank2AngleZ=-0.0051),
        dict(Tank1AngleY=0.0, Tank1AngleZ=-12.3456, Tank2AngleY=-327.6749, Tank2AngleZ=45.6789),
    ],
    # The IMU's truth (same scaling as the IMU frames, no E2E) and the altimeter (24-bit signed
    # height across three bytes, a one-bit flag, E2E).
    "VEH_TRUTH_RATE": [
        dict(RateX=-3.2768, RateY=3.2767, RateZ=0.00012345),
        dict(RateX=0.5, RateY=-0.00006, RateZ=-1.98764),
    ],
    "VEH_TRUTH_ACCEL": [
        dict(SpecForceX=9.80665, SpecForceY=-65.536, SpecForceZ=65.534),
        dict(SpecForceX=-0.0031, SpecForceY=0.0009, SpecForceZ=-30.0001),
    ],
    # The landing (issue 14): the flight computer's vehicle command (a signed throttle wide
    # enough for out-of-range values, the flags, eight RCS bits, E2E) and the landing telemetry.
    "TVC_VEHICLE_CMD": [
        dict(Throttle=0.599, EngineOn=1, LegsDeploy=0, Rcs1=1, Rcs2=0, Rcs3=0, Rcs4=1, Rcs5=0, Rcs6=0, Rcs7=0,
             Rcs8=1, Counter=5, CRC=0x3C),
        dict(Throttle=-3.2768, EngineOn=0, LegsDeploy=1, Rcs1=0, Rcs2=1, Rcs3=1, Rcs4=0, Rcs5=1, Rcs6=1, Rcs7=1,
             Rcs8=0, Counter=15, CRC=0),
        dict(Throttle=3.2767, EngineOn=1, LegsDeploy=1, Rcs1=0, Rcs2=0, Rcs3=0, Rcs4=0, Rcs5=0, Rcs6=0, Rcs7=0,
             Rcs8=0, Counter=0, CRC=255),
    ],
    "VEH_LEG1": [
        dict(Lambda=2.0071, Latched=1, Contact=1, TipHeight=-0.0123, Load=5964.9),
        dict(Lambda=-3.2768, Latched=0, Contact=0, TipHeight=32.767, Load=131070),
    ],
    "VEH_LEG4": [
        dict(Lambda=3.2767, Latched=1, Contact=0, TipHeight=-32.768, Load=0),
    ],
    "VEH_LANDING": [
        dict(HeightAboveGround=19.99, Clearance=-0.0149, ContactsTouching=4, Touchdown=1, EngineOn=1,
             ThrottleTarget=0.601, RcsFiring=0xA5, RcsPropellant=9.876),
        dict(HeightAboveGround=-327.68, Clearance=81.91, ContactsTouching=15, Touchdown=0, EngineOn=0,
             ThrottleTarget=1.275, RcsFiring=255, RcsPropellant=40.95),
        dict(HeightAboveGround=327.67, Clearance=-81.92, ContactsTouching=0, Touchdown=1, EngineOn=1,
             ThrottleTarget=0.0, RcsFiring=0, RcsPropellant=0.0),
    ],
    "VEH_ALTIMETER": [
        dict(Height=-83886.08, Valid=1, Counter=7, CRC=0x11),
        dict(Height=83886.07, Valid=0, Counter=15, CRC=0),
        dict(Height=12.3449, Valid=1, Counter=0, CRC=255),
        dict(Height=-0.004, Valid=1, Counter=3, CRC=0x80),
    ],
}

# Saturation: physical values outside the DBC range. The expected payload is cantools'
# encoding of the values clipped to [minimum, maximum] (cantools itself refuses them);
# the Rust codec must write the same bytes and report each out-of-range value as clamped.
SATURATE = {
    "VEH_IMU_RATE": [dict(RateX=5.0, RateY=-10.0, RateZ=3.27675, Counter=1, CRC=0)],
    "VEH_IMU_ACCEL": [dict(SpecForceX=1e6, SpecForceY=-65.6, SpecForceZ=0.5, Counter=2, CRC=0)],
    "VEH_ATTITUDE": [dict(QuatW=1.0, QuatX=-1.5, QuatY=0.25, QuatZ=2.0)],
    "VEH_NAV_POS": [dict(PosX=20000.0, PosY=-1e6, PosZ=10485.76)],
    "VEH_NAV_VEL": [dict(VelX=-2000.0, VelY=1048.58, VelZ=-1e9)],
    "VEH_ENGINE": [dict(GimbalPitch=40.0, GimbalYaw=-33.0, Thrust=-5.0, PropellantMass=7000.0)],
    "VEH_SLOSH": [dict(Tank1AngleY=400.0, Tank1AngleZ=-400.0, Tank2AngleY=-327.69, Tank2AngleZ=3.0)],
    "VEH_TRUTH_RATE": [dict(RateX=3.3, RateY=-3.28, RateZ=0.1)],
    "VEH_TRUTH_ACCEL": [dict(SpecForceX=-70.0, SpecForceY=65.6, SpecForceZ=1.0)],
    "VEH_ALTIMETER": [dict(Height=1e5, Valid=1, Counter=1, CRC=0), dict(Height=-9e4, Valid=0, Counter=2, CRC=0)],
    "TVC_STATE": [dict(Pitch=-40.0, Yaw=32.8, SimCycle=7, Counter=0, Watchdog=1, CRC=0)],
    "TVC_VEHICLE_CMD": [dict(Throttle=5.0, EngineOn=1, LegsDeploy=0, Rcs1=0, Rcs2=0, Rcs3=0, Rcs4=0, Rcs5=0,
                             Rcs6=0, Rcs7=0, Rcs8=0, Counter=3, CRC=0)],
    "VEH_LEG2": [dict(Lambda=4.0, Latched=1, Contact=1, TipHeight=-40.0, Load=2.0e5)],
    "VEH_LANDING": [dict(HeightAboveGround=500.0, Clearance=-100.0, ContactsTouching=20, Touchdown=1, EngineOn=1,
                         ThrottleTarget=1.5, RcsFiring=0, RcsPropellant=-1.0)],
}

# Raw (unscaled) values, for 64-bit patterns that an f64 cannot carry.
RAW = {
    "FULL64_INTEL": [dict(U64=0x0123456789ABCDEF), dict(U64=0xFEDCBA9876543210)],
    "FULL64_MOTO": [dict(S64=-0x0123456789ABCDEF), dict(S64=0x7FFFFFFFFFFFFFFF)],
    "BIG_FD": [dict(FdHead=3, FdIntel64=-0x0123456789ABCDEF, FdMoto33=-0xF2345678, FdMoto12=0x5A5, FdTail=0xA5A)],
}


def f64(value) -> str:
    """A Rust f64 literal that parses to the same double as Python's float(value)."""
    text = repr(float(value))
    return text if ("." in text or "e" in text) else text + ".0"


def pairs_f64(values: dict) -> str:
    return "&[" + ", ".join(f'("{k}", {f64(v)})' for k, v in values.items()) + "]"


def pairs_raw(values: dict) -> str:
    return "&[" + ", ".join(f'("{k}", {int(v)})' for k, v in values.items()) + "]"


def rust_bytes(data: bytes) -> str:
    return "&[" + ", ".join(f"0x{b:02X}" for b in data) + "]"


def database_for(name: str, codec, bench):
    return codec if name in {m.name for m in codec.messages} else bench


def print_encode_vectors(db, name: str, sets) -> None:
    """One `EncodeVector` per value set: cantools' encoding and its decoding of it."""
    for values in sets:
        data = db.encode_message(name, values)
        decoded = db.decode_message(name, data, decode_choices=False)
        print(f'    EncodeVector {{ message: "{name}", values: {pairs_f64(values)}, '
              f"data: {rust_bytes(data)}, decoded: {pairs_f64(decoded)} }},")


def main() -> None:
    codec = cantools.database.load_file(str(CODEC_DBC))
    bench = cantools.database.load_file(str(BENCH_DBC))
    print(f"// @generated by tests/data/gen_cantools_vectors.py with cantools {cantools.__version__}.")
    print("// Do not edit: regenerate (see the script's docstring).")
    print()
    print("/// `data` = cantools `db.encode_message(message, values)`;")
    print("/// `decoded` = cantools `db.decode_message(message, data)`.")
    print("pub const ENCODE: &[EncodeVector] = &[")
    for name, sets in PHYSICAL.items():
        print_encode_vectors(database_for(name, codec, bench), name, sets)
    print("];")
    print()
    print("/// Out-of-range values: `data` = cantools `db.encode_message(message, clipped)` with every")
    print("/// value clipped to its signal's [minimum, maximum]; `clamped` = the signals outside it.")
    print("pub const SATURATE: &[SaturateVector] = &[")
    for name, sets in SATURATE.items():
        db = database_for(name, codec, bench)
        msg = db.get_message_by_name(name)
        for values in sets:
            clipped, clamped = {}, []
            for k, v in values.items():
                sig = msg.get_signal_by_name(k)
                c = min(max(v, sig.minimum), sig.maximum)
                if c != v:
                    clamped.append(k)
                clipped[k] = c
            data = db.encode_message(name, clipped)
            names = ", ".join(f'"{k}"' for k in clamped)
            print(f'    SaturateVector {{ message: "{name}", values: {pairs_f64(values)}, '
                  f"data: {rust_bytes(data)}, clamped: &[{names}] }},")
    print("];")
    print()
    print("/// `data` = cantools `db.encode_message(message, raw, scaling=False)`.")
    print("pub const RAW: &[RawVector] = &[")
    for name, sets in RAW.items():
        db = database_for(name, codec, bench)
        for values in sets:
            data = db.encode_message(name, values, scaling=False)
            assert db.decode_message(name, data, scaling=False) == values
            print(f'    RawVector {{ message: "{name}", raw: {pairs_raw(values)}, data: {rust_bytes(data)} }},')
    print("];")
    print()
    print("/// Arbitrary payloads: `values` = cantools `db.decode_message(message, data)`,")
    print("/// `raw` = the same with `scaling=False` (signed raw values sign-extended).")
    print("pub const DECODE: &[DecodeVector] = &[")
    rng = random.Random(20240611)
    for db in (codec, bench):
        for msg in db.messages:
            for _ in range(3):
                data = bytes(rng.randrange(256) for _ in range(msg.length))
                values = db.decode_message(msg.name, data, decode_choices=False)
                raw = db.decode_message(msg.name, data, decode_choices=False, scaling=False)
                print(f'    DecodeVector {{ message: "{msg.name}", data: {rust_bytes(data)}, '
                      f"values: {pairs_f64(values)}, raw: {pairs_raw(raw)} }},")
    print("];")
    print()
    print("/// IEEE float signals of float_test.dbc: `data` = cantools `db.encode_message(message, values)`,")
    print("/// `decoded` = cantools `db.decode_message(message, data)`.")
    print("pub const FLOAT: &[EncodeVector] = &[")
    floats = cantools.database.load_file(str(FLOAT_DBC))
    for name, sets in FLOATS.items():
        print_encode_vectors(floats, name, sets)
    print("];")
    print()
    print("/// The shipped tvc_bench.dbc as cantools reads it.")
    print("pub const BENCH_MESSAGES: &[BenchMessage] = &[")
    for msg in bench.messages:
        sigs = ", ".join(
            f'("{s.name}", {s.start}, {s.length}, {str(s.byte_order == "big_endian").lower()}, '
            f"{str(s.is_signed).lower()}, {f64(s.scale)}, {f64(s.offset)}, {f64(s.minimum)}, {f64(s.maximum)})"
            for s in msg.signals
        )
        cycle = "None" if msg.cycle_time is None else f"Some({msg.cycle_time})"
        sender = msg.senders[0] if msg.senders else None
        print(f'    BenchMessage {{ name: "{msg.name}", id: {msg.frame_id:#x}, extended: {str(msg.is_extended_frame).lower()}, '
              f'len: {msg.length}, cycle_time_ms: {cycle}, sender: "{sender}", signals: &[{sigs}] }},')
    print("];")


if __name__ == "__main__":
    main()

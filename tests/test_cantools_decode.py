"""The simulator's frames, checked with independent tools.

- cantools (loading the shipped DBC) decodes every frame the simulator sent -- as the peer
  captured it on the bus, and as the data hex in tx_frames.jsonl -- to the values the simulator
  logged for it;
- the frames on the bus equal the logged frames one to one (count, order, ID, bytes);
- every captured frame passes the independent Python CRC and alive-counter check;
- the frame schedule is the contract's: EMA1_STATUS, EMA2_STATUS when k % 5 == 0, then
  TVC_STATE (always last) with SimCycle = k.
"""

import math

import cantools

from tvc_peer.e2e import E2EProfile, StrictCounterMonitor

CYCLES = 200


def profile(k):
    # signed values on both axes, changing, so that every signal's sign and scale is used
    if k < 5:
        return (0.0, 0.0)
    if k < 100:
        return (2.0, -1.5)
    return (-1.25, 0.5)


def close(a, b):
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def test_frames_decode_and_match_log(bench, dbc_path, period_s):
    run = bench(CYCLES, profile)
    run.assert_common()
    db = cantools.database.load_file(str(dbc_path))
    captured = run.emu.received
    logged = run.tx_frames

    assert len(captured) == len(logged), \
        f"bus carried {len(captured)} frames, tx_frames.jsonl lists {len(logged)}"
    mismatches = []
    for i, (cap, log) in enumerate(zip(captured, logged)):
        where = f"frame #{i} (cycle {cap.cycle})"
        if (cap.arbitration_id, cap.is_extended, cap.data.hex()) != \
                (log["id"], log["extended"], log["data"].lower()):
            mismatches.append(f"{where}: bus 0x{cap.arbitration_id:03X} {cap.data.hex()} "
                              f"vs log 0x{log['id']:03X} {log['data']}")
            continue
        msg = db.get_message_by_frame_id(cap.arbitration_id)
        if log["name"] != msg.name:
            mismatches.append(f"{where}: log name {log['name']}, DBC name {msg.name}")
        if log["cycle"] != cap.cycle:
            mismatches.append(f"{where}: log cycle {log['cycle']}, arrived in the window of cycle {cap.cycle}")
        if not close(log["t_s"], (log["cycle"] + 1) * period_s):
            mismatches.append(f"{where}: log t_s {log['t_s']}, expected (cycle+1)*T = {(log['cycle'] + 1) * period_s}")
        from_bus = db.decode_message(cap.arbitration_id, cap.data, decode_choices=False)
        from_hex = db.decode_message(log["id"], bytes.fromhex(log["data"]), decode_choices=False)
        if set(log["signals"]) != set(from_bus):
            mismatches.append(f"{where}: logged signals {sorted(log['signals'])}, DBC has {sorted(from_bus)}")
        for name, value in from_bus.items():
            lv = log["signals"].get(name)
            if lv is None or not close(float(lv), float(value)) or not close(float(from_hex[name]), float(value)):
                mismatches.append(f"{where} {msg.name}.{name}: cantools {value} (hex {from_hex[name]}), logged {lv}")
    assert not mismatches, f"{len(mismatches)} mismatches:\n" + "\n".join(mismatches[:30])

    # independent E2E check of every captured frame (the emulator checks on the fly as well)
    profiles = {m.frame_id: E2EProfile.from_message(m) for m in db.messages}
    monitors = {fid: StrictCounterMonitor(p.counter_modulus) for fid, p in profiles.items() if p}
    e2e_bad = []
    for cap in captured:
        p = profiles[cap.arbitration_id]
        assert p is not None, f"simulator sent unprotected {cap.arbitration_id:#x}"
        if not p.crc_ok(cap.data):
            e2e_bad.append(f"#{cap.index} 0x{cap.arbitration_id:03X} {cap.data.hex()}: CRC "
                           f"{cap.data[p.crc_byte]:#04x}, expected {p.compute_crc(cap.data):#04x}")
        fault = monitors[cap.arbitration_id].check(p.counter_of(cap.data))
        if fault:
            e2e_bad.append(f"#{cap.index} 0x{cap.arbitration_id:03X}: {fault}")
    assert not e2e_bad, f"{len(e2e_bad)} frames fail the E2E check:\n" + "\n".join(e2e_bad[:20])

    # the values on the bus are the model values the simulator logged for the same cycle in
    # signals.csv, quantised to the DBC resolution (allowing one LSB, rounding mode unspecified)
    columns = {
        "TVC_STATE": {"Pitch": "gimbal.pitch_meas_deg", "Yaw": "gimbal.yaw_meas_deg"},
        "EMA1_STATUS": {"Stroke": "ema1.stroke_true_mm", "StrokeRate": "ema1.stroke_rate_mm_s", "MotorSpeed": "ema1.motor_speed_true_rad_s",
                        "MotorTorque": "ema1.motor_torque_n_m", "Force": "ema1.force_true_n"},
        "EMA2_STATUS": {"Stroke": "ema2.stroke_true_mm", "StrokeRate": "ema2.stroke_rate_mm_s", "MotorSpeed": "ema2.motor_speed_true_rad_s",
                        "MotorTorque": "ema2.motor_torque_n_m", "Force": "ema2.force_true_n"},
    }
    sig_csv = run.signals
    quant_bad = []
    for cap in captured:
        msg = db.get_message_by_frame_id(cap.arbitration_id)
        for name, col in columns[msg.name].items():
            sig = msg.get_signal_by_name(name)
            model_value = sig_csv[col][cap.cycle]
            if not (sig.minimum <= model_value <= sig.maximum):
                continue  # clamped to the DBC range: not a quantisation question
            if abs(cap.signals[name] - model_value) > sig.scale * (1 + 1e-9):
                quant_bad.append(f"cycle {cap.cycle} {msg.name}.{name}: bus {cap.signals[name]}, "
                                 f"signals.csv {col} {model_value} (LSB {sig.scale})")
    assert not quant_bad, (f"{len(quant_bad)} bus values are not the logged model values quantised:\n"
                           + "\n".join(quant_bad[:20]))

    # schedule per cycle
    by_cycle = {}
    for cap in captured:
        by_cycle.setdefault(cap.cycle, []).append(cap)
    bad_sched = []
    for k in range(CYCLES):
        ids = [c.arbitration_id for c in by_cycle.get(k, [])]
        want = "EMA1_STATUS, EMA2_STATUS, then TVC_STATE" if k % 5 == 0 else "TVC_STATE only"
        if not ids or ids[-1] != 0x180 or sorted(ids[:-1]) != ([0x201, 0x202] if k % 5 == 0 else []):
            bad_sched.append(f"cycle {k}: {[hex(i) for i in ids]}, expected {want}")
        elif by_cycle[k][-1].signals["SimCycle"] != k:
            bad_sched.append(f"cycle {k}: SimCycle {by_cycle[k][-1].signals['SimCycle']}")
    assert not bad_sched, "frame schedule differs from the contract:\n" + "\n".join(bad_sched[:20])

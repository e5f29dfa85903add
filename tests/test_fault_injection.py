"""Issue 6: fault injection, scheduled in the configuration and switched over CAN (vcan,
stepped clock, deterministic).

The default config plus a scenario of four faults; the peer holds a 1 deg pitch command:

0. `sensor_bias` of 1 mm on EMA1's stroke transducer from 0.3 s: the simulated EMA controller
   closes its loop on the biased reading, so the reading (EMA1_STATUS.Stroke on the bus) holds
   the command while the true stroke (signals.csv ema1.stroke_true_mm) sits 1 mm short of it;
1. `drop` of EMA2_STATUS from 0.5 to 0.6 s: none of its frames in cycles 500..599;
2. `corrupt` of EMA1_STATUS from 0.7 to 0.8 s: each of its frames there fails the peer's CRC
   check, and only those;
3. `babble` of 3 frames per cycle with VEH_SLOSH's ID, unscheduled: switched on over CAN
   (FAULT_CMD index 3, `Bench.fault_on`) before SYNC 900 and off before SYNC 950, so exactly
   150 of them, all in cycles 900..949.
summary.json reports each fault's activations and frames; rx.fault_cmds counts the switches.
"""

import numpy as np

from tvc_peer import Bench

CYCLES = 1200
SWITCH_ON, SWITCH_OFF = 900, 950
SCENARIO = """
[[fault]]
name = "lvdt1 bias"
kind = "sensor_bias"
target = "EMA1"
at_s = 0.3
value = 0.001

[[fault]]
name = "ema2 status lost"
kind = "drop"
target = "EMA2_STATUS"
at_s = 0.5
until_s = 0.6

[[fault]]
name = "ema1 status corrupted"
kind = "corrupt"
target = "EMA1_STATUS"
at_s = 0.7
until_s = 0.8

[[fault]]
name = "babble"
kind = "babble"
target = "VEH_SLOSH"
value = 3
"""


def test_scheduled_and_switched_faults(tvc_hil_bin, vcan_iface, dbc_path, config_path, period_s, tmp_path):
    import cantools

    db = cantools.database.load_file(str(dbc_path))
    with Bench(tvc_hil_bin, iface=vcan_iface, config=config_path, dbc=dbc_path, cycles=CYCLES,
               out=tmp_path / "run", faults=SCENARIO) as bench:
        assert bench.period_s == period_s and bench.fault_names[3] == "babble"
        bench.command(pitch_deg=1.0, yaw_deg=0.0)   # held every cycle
        bench.step(SWITCH_ON)
        bench.fault_on(3)                            # FAULT_CMD before SYNC 900
        bench.step(SWITCH_OFF - SWITCH_ON)
        bench.fault_off("babble")                    # the same fault by name, before SYNC 950
        # leaving the block runs cycles 950..1199 with the command held
    run = bench.result()

    ema1, ema2 = (db.get_message_by_name(n).frame_id for n in ("EMA1_STATUS", "EMA2_STATUS"))
    # The only protocol problems the peer may see are the ones the scenario makes: CRC errors of
    # EMA1_STATUS in the corrupt window, and EMA2_STATUS's counter jump after its gap.
    expected_problem = lambda p: ("EMA1_STATUS: CRC" in p) or ("EMA2_STATUS" in p and "cycle 600)" in p)
    others = [p for p in run.common_problems() if not expected_problem(p)]
    assert not others, "\n".join(others[:20])

    by_cycle = {}
    for rec in run.emu.received:
        by_cycle.setdefault(rec.cycle, []).append(rec)
    status_cycles = [k for k in range(CYCLES) if k % 5 == 0]
    for k in status_cycles:
        ids = [r.arbitration_id for r in by_cycle[k]]
        assert (ema2 in ids) == (not 500 <= k < 600), f"cycle {k}: EMA2_STATUS {'missing' if ema2 not in ids else 'sent'}"
        rec1 = [r for r in by_cycle[k] if r.arbitration_id == ema1]
        assert len(rec1) == 1, f"cycle {k}: {len(rec1)} EMA1_STATUS"
        crc_bad = rec1[0].e2e_error is not None and "CRC" in rec1[0].e2e_error
        assert crc_bad == (700 <= k < 800), f"cycle {k}: EMA1_STATUS CRC {'bad' if crc_bad else 'good'}"
    babble = [r.cycle for r in bench.frames("VEH_SLOSH")]
    assert len(babble) == 150 and set(babble) == set(range(900, 950)), f"{len(babble)} babble frames in {set(babble)}"

    # The bias: the reading holds the command, the true stroke is 1 mm short (settled, the end).
    cmd_mm = np.array(run.signals["ema1.stroke_cmd_mm"][-100:])
    true_mm = np.array(run.signals["ema1.stroke_true_mm"][-100:])
    assert np.max(np.abs(true_mm - (cmd_mm - 1.0))) < 0.005, "true stroke = command - bias"
    reading = [r.signals["Stroke"] for r in bench.frames("EMA1_STATUS", CYCLES - 100, CYCLES)]
    assert max(abs(v - cmd_mm[-1]) for v in reading) <= 0.01 + 1e-9, f"reading {reading[:3]} vs command {cmd_mm[-1]}"

    faults = {f["name"]: f for f in run.summary["faults"]}
    assert faults["lvdt1 bias"]["first_active_cycle"] == 300 and faults["lvdt1 bias"]["active_cycles"] == CYCLES - 300
    assert faults["ema2 status lost"]["frames_affected"] == 20
    assert faults["ema1 status corrupted"]["frames_affected"] == 20
    assert (faults["babble"]["activations"], faults["babble"]["active_cycles"], faults["babble"]["frames_affected"]) \
        == (1, 50, 150)
    assert run.summary["rx"]["fault_cmds"] == 2

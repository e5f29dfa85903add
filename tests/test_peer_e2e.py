"""Unit tests of the Python peer itself (no simulator, no vcan needed).

The E2E code is checked against published CRC-8 SAE J1850 check values, so that the
independent check used on the simulator's frames is itself trustworthy. The emulator's
lockstep mechanics are checked against a tiny contract-following fake on python-can's
in-process virtual bus.
"""

import random
import threading

import can
import cantools
import numpy as np
import pytest

from tvc_peer import e2e
from tvc_peer.analysis import LoopDesign, step_figures
from tvc_peer.contract import SimRxModel, UndefinedByContract
from tvc_peer.fc_emulator import FcEmulator, RawFrame, StepTimeout, main, step_profile


@pytest.fixture(scope="module")
def db(dbc_path):
    return cantools.database.load_file(str(dbc_path))


# -- CRC ------------------------------------------------------------------------------------

def test_crc_check_value():
    assert e2e.crc8_sae_j1850(b"123456789") == 0x4B
    assert e2e.crc8_sae_j1850_bitwise(b"123456789") == 0x4B


@pytest.mark.parametrize("data,crc", [
    # AUTOSAR SWS CRC Library, CRC8 (SAE J1850) check values
    ("00000000", 0x59),
    ("F20183", 0x37),
    ("0FAA0055", 0x79),
    ("00FF5511", 0xB8),
    ("332255AABBCCDDEEFF", 0xCB),
    ("926B55", 0x8C),
    ("FFFFFFFF", 0x74),
    ("", 0x00),  # init 0xFF xor out 0xFF
])
def test_crc_published_vectors(data, crc):
    assert e2e.crc8_sae_j1850(bytes.fromhex(data)) == crc
    assert e2e.crc8_sae_j1850_bitwise(bytes.fromhex(data)) == crc


def test_crc_table_matches_bitwise():
    rng = random.Random(1)
    for n in range(300):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(12)))
        assert e2e.crc8_sae_j1850(data) == e2e.crc8_sae_j1850_bitwise(data)


# -- seal / verify on the DBC messages ---------------------------------------------------------

def test_profiles_from_dbc(db):
    profiles = {m.name: e2e.E2EProfile.from_message(m) for m in db.messages}
    assert profiles["SYNC"] is None
    for name, fid in (("TVC_CMD", 0x100), ("TVC_STATE", 0x180), ("EMA1_STATUS", 0x201), ("EMA2_STATUS", 0x202)):
        p = profiles[name]
        assert (p.frame_id, p.data_id, p.crc_byte, p.counter_bits, p.length) == (fid, fid, 7, 4, 8)
    assert profiles["TVC_CMD"].counter_start == 48
    assert profiles["EMA1_STATUS"].counter_start == 52


def test_seal_covers_data_id_low_byte_first_then_payload(db):
    cmd = db.get_message_by_name("TVC_CMD")
    data = e2e.seal(cmd, {"PitchCmd": 1.234, "YawCmd": -0.5}, counter=7)
    assert data[:2] == (1234).to_bytes(2, "little")
    assert data[2:4] == (-500).to_bytes(2, "little", signed=True)
    assert data[6] & 0x0F == 7
    assert data[7] == e2e.crc8_sae_j1850(bytes([0x00, 0x01]) + data[:7])
    r = e2e.verify(cmd, data)
    assert r.crc_ok and r.counter == 7 and r.found_crc == r.expected_crc
    state = db.get_message_by_name("TVC_STATE")
    sdata = e2e.seal(state, {"Pitch": 2.0, "Yaw": 0.0, "SimCycle": 513, "Watchdog": 0}, counter=15)
    assert sdata[7] == e2e.crc8_sae_j1850(bytes([0x80, 0x01]) + sdata[:7])
    assert db.decode_message(0x180, sdata)["SimCycle"] == 513


def test_every_single_bit_flip_is_detected(db):
    cmd = db.get_message_by_name("TVC_CMD")
    data = e2e.seal(cmd, {"PitchCmd": 2.0, "YawCmd": 0.0}, counter=3)
    for bit in range(64):
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert not e2e.verify(cmd, bytes(bad)).crc_ok, bit


def test_same_payload_on_another_id_has_another_crc(db):
    p_cmd = e2e.E2EProfile.from_message(db.get_message_by_name("TVC_CMD"))
    p_state = e2e.E2EProfile.from_message(db.get_message_by_name("TVC_STATE"))
    payload = bytes(8)
    assert p_cmd.compute_crc(payload) != p_state.compute_crc(payload)


# -- counters -----------------------------------------------------------------------------

def test_counter_sender_wraps():
    s = e2e.CounterSender(16, start=14)
    assert [s.take() for _ in range(4)] == [14, 15, 0, 1]


def test_strict_counter_monitor():
    m = e2e.StrictCounterMonitor(16)
    assert m.check(9) is None  # first: any
    assert [m.check(c) for c in (10, 11, 12, 13, 14, 15, 0)] == [None] * 7
    assert m.check(0) is not None  # repeated
    assert m.check(2) is not None  # skipped 1


def test_contract_receiver_rules():
    r = e2e.ContractReceiver(16, max_delta=2)
    assert r.check(True, 5) == "accepted"          # first frame: any counter
    assert r.check(True, 6) == "accepted"          # delta 1
    assert r.check(True, 8) == "accepted"          # delta 2
    assert r.check(True, 8) == "bad_counter"       # delta 0: rejected, state unchanged
    assert r.check(False, 9) == "bad_crc"
    assert r.check(True, 9) == "accepted"          # bad CRC frame left the state alone
    assert r.check(True, 13) == "bad_counter"      # delta 4: rejected, resync on 13
    assert r.check(True, 14) == "accepted"
    assert r.check(True, 15) == "accepted"
    assert r.check(True, 1) == "accepted"          # 15 -> 1 is delta 2 across the wrap


def test_sim_rx_model_classifies_frames(db):
    m = SimRxModel(db)
    cmd = db.get_message_by_name("TVC_CMD")
    ok = lambda c, p: e2e.seal(cmd, {"PitchCmd": p, "YawCmd": 0.0}, c)
    assert m.feed(0x100, ok(0, 1.0)) == "cmd_accepted"
    assert m.feed(0x080, b"\x00") == "sync"
    bad = bytearray(ok(1, 3.0)); bad[7] ^= 0xFF
    assert m.feed(0x100, bytes(bad)) == "bad_crc"
    assert m.feed(0x100, ok(0, 3.0)) == "bad_counter"
    assert m.feed(0x555, bytes(8)) == "unknown_id"
    assert m.feed(0x100, ok(1, 3.0), is_extended=True) == "unknown_id"
    assert m.feed(0x100, ok(1, 3.0)[:5]) == "bad_dlc"
    assert m.feed(0x080, b"") == "bad_dlc"
    assert m.feed(0x080, b"\x01") == "sync"
    assert m.command == (1.0, 0.0)
    assert m.cycle_commands == [(1.0, 0.0), (1.0, 0.0)]
    assert m.counts == {"frames": 9, "sync": 2, "cmd_accepted": 1, "bad_crc": 1, "bad_counter": 1,
                        "unknown_id": 2, "bad_dlc": 2, "fault_cmds": 0, "demand_accepted": 0,
                        "vehicle_cmd_accepted": 0, "vehicle_cmd_e2e_errors": 0}
    # A fault switch, and a board's demand (its own counter state, like TVC_CMD's).
    assert m.feed(0x1E0, bytes(2)) == "fault_cmds"
    demand = db.get_message_by_name("EMA1_DEMAND")
    assert m.feed(0x110, e2e.seal(demand, {"TorqueDemand": 1.0}, counter=4)) == "demand_accepted"
    assert m.feed(0x110, e2e.seal(demand, {"TorqueDemand": 1.0}, counter=4)) == "bad_counter"
    assert m.counts == {"frames": 12, "sync": 2, "cmd_accepted": 1, "bad_crc": 1, "bad_counter": 2,
                        "unknown_id": 2, "bad_dlc": 2, "fault_cmds": 1, "demand_accepted": 1,
                        "vehicle_cmd_accepted": 0, "vehicle_cmd_e2e_errors": 0}
    # The vehicle command: its own counter state; a rejection is also a vehicle E2E error.
    vcmd = db.get_message_by_name("TVC_VEHICLE_CMD")
    flags = {"EngineOn": 1, "LegsDeploy": 0, **{f"Rcs{n}": 0 for n in range(1, 9)}}
    v = lambda c: e2e.seal(vcmd, {"Throttle": 0.6, **flags}, c)
    assert m.feed(0x101, v(7)) == "vehicle_cmd_accepted"
    bad = bytearray(v(8)); bad[7] ^= 0x01
    assert m.feed(0x101, bytes(bad)) == "bad_crc"
    assert m.feed(0x101, v(7)) == "bad_counter"
    assert m.feed(0x101, v(8)) == "vehicle_cmd_accepted"
    assert (m.counts["vehicle_cmd_accepted"], m.counts["vehicle_cmd_e2e_errors"]) == (2, 2)
    assert (m.counts["bad_crc"], m.counts["bad_counter"], m.counts["cmd_accepted"]) == (2, 3, 1)
    with pytest.raises(UndefinedByContract):
        m.feed(0x180, bytes(8))


# -- analysis -----------------------------------------------------------------------------

def test_step_figures_of_a_first_order_lag():
    tau = 0.02
    t = np.arange(0, 0.3, 1e-3)
    y = 1 - np.exp(-t / tau)
    f = step_figures(t, y, 0.0, 1.0)
    assert f.rise_time == pytest.approx(tau * np.log(9), rel=2e-3)
    assert f.overshoot_pct == pytest.approx(0.0, abs=1e-4)
    assert f.settling_time == pytest.approx(tau * np.log(50), rel=2e-3)


def test_prediction_matches_an_rk4_integration_of_the_ode():
    # x''' + a1 x'' + a2 x' + a3 x = u (unit step), y = b1 x' + b0 x: integrated independently
    # (plain floats: numpy on 3-vectors is slow under the VM's emulation)
    d = LoopDesign(30.0, 0.7, 30.0)
    num, den = d.transfer_function()
    a1, a2, a3 = (float(v) for v in den[1:] / den[0])
    b1, b0 = (float(v) for v in num / den[0])

    def f(s0, s1, s2):
        return s1, s2, 1.0 - a1 * s2 - a2 * s1 - a3 * s0

    h, s, ys = 1e-4, (0.0, 0.0, 0.0), []
    for _ in range(1500):  # 0.15 s: rise, peak and the way down
        k1 = f(*s)
        k2 = f(*(v + h / 2 * k for v, k in zip(s, k1)))
        k3 = f(*(v + h / 2 * k for v, k in zip(s, k2)))
        k4 = f(*(v + h * k for v, k in zip(s, k3)))
        s = tuple(v + h / 6 * (p + 2 * q + 2 * r + w) for v, p, q, r, w in zip(s, k1, k2, k3, k4))
        ys.append(b1 * s[1] + b0 * s[0])
    t = np.arange(1, 1501) * h
    _, grid = d.step(0.15, dt=h)
    assert np.max(np.abs(grid[1:] - np.array(ys))) < 1e-9
    assert np.max(np.abs(d.step_at(t[::50]) - np.array(ys)[::50])) < 1e-9


def test_prediction_has_unit_dc_gain_and_superposes():
    d = LoopDesign(30.0, 0.7, 30.0)
    t, y = d.step(2.0, dt=1e-3)
    assert y[-1] == pytest.approx(1.0, abs=1e-6)
    t_eval = np.arange(1, 1001) * 1e-3
    r = d.response([(0.1, 2.0), (0.5, 0.5)], t_eval)
    assert np.all(r[t_eval <= 0.1] == 0.0)
    assert r[-1] == pytest.approx(0.5, abs=1e-3)
    i = 300
    assert r[i] == pytest.approx(2.0 * np.interp(t_eval[i] - 0.1, t, y), abs=1e-9)


# -- emulator mechanics against a fake simulator on the virtual bus -----------------------

class FakeSim(threading.Thread):
    """Follows the contract minimally: on SYNC k sends EMA1/EMA2 (k % 5 == 0) then TVC_STATE(k)
    with Pitch/Yaw = last valid command. `misbehave` breaks one rule for the tests."""

    def __init__(self, db, channel, misbehave=None, stop_after=None):
        super().__init__(daemon=True)
        self.db, self.misbehave, self.stop_after = db, misbehave, stop_after
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.senders = {fid: e2e.CounterSender(16) for fid in (0x180, 0x201, 0x202)}
        self.stop = threading.Event()
        self.model = SimRxModel(db)

    def send(self, name, signals):
        msg = self.db.get_message_by_name(name)
        data = bytearray(e2e.seal(msg, signals, self.senders[msg.frame_id].take()))
        if self.misbehave == "bad_crc" and name == "TVC_STATE":
            data[7] ^= 1
        self.bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))

    def run(self):
        k = 0
        while not self.stop.is_set():
            m = self.bus.recv(0.05)
            if m is None:
                continue
            if self.model.feed(m.arbitration_id, bytes(m.data), m.is_extended_id) != "sync":
                continue
            if self.stop_after is not None and k >= self.stop_after:
                continue
            pitch, yaw = self.model.command or (0.0, 0.0)
            if k % 5 == 0:
                ema = {"Stroke": 1.0, "StrokeRate": 0, "MotorSpeed": 0, "MotorTorque": 0, "Force": 0}
                self.send("EMA1_STATUS", ema)
                self.send("EMA2_STATUS", ema)
            self.send("TVC_STATE", {"Pitch": pitch, "Yaw": yaw, "SimCycle": k & 0xFFFF, "Watchdog": 0})
            if self.misbehave == "extra" and k == 3:
                self.send("TVC_STATE", {"Pitch": pitch, "Yaw": yaw, "SimCycle": 999, "Watchdog": 0})
            k += 1


def _session(db, dbc_path, channel, cycles, misbehave=None, stop_after=None, **kw):
    fake = FakeSim(db, channel, misbehave, stop_after)
    fake.start()
    try:
        with FcEmulator(channel, dbc_path, interface="virtual", cycle_timeout=0.5) as emu:
            emu.run(cycles, step_profile(2.0, step_at=3), **kw)
    finally:
        fake.stop.set()
        fake.join()
        fake.bus.shutdown()
    return emu, fake


def test_emulator_lockstep_against_fake(db, dbc_path):
    inject = {4: [RawFrame(0x555, b"\x01\x02"), RawFrame(0x080, b"")]}
    emu, fake = _session(db, dbc_path, "peer-ok", 12, injections=inject, quiet_s=0.02)
    emu.assert_clean()
    assert sorted(emu.states) == list(range(12))
    assert [emu.states[k].signals["Pitch"] for k in (0, 2, 3, 11)] == [0.0, 0.0, 2.0, 2.0]
    ids = [r.arbitration_id for r in emu.received if r.cycle == 5]
    assert ids == [0x201, 0x202, 0x180]
    assert fake.model.counts["unknown_id"] == 1 and fake.model.counts["bad_dlc"] == 1
    assert [f.kind for f in emu.sent[:2]] == ["cmd", "sync"]


def test_emulator_flags_bad_crc(db, dbc_path):
    emu, _ = _session(db, dbc_path, "peer-crc", 3, misbehave="bad_crc")
    assert len(emu.e2e_errors) == 3 and "CRC" in emu.e2e_errors[0]


def test_emulator_flags_frame_between_cycles(db, dbc_path):
    emu, _ = _session(db, dbc_path, "peer-extra", 8, misbehave="extra")
    assert any("SimCycle=999" in a or "arrived before SYNC" in a for a in emu.anomalies), emu.anomalies


def test_emulator_times_out_with_clear_error(db, dbc_path):
    with pytest.raises(StepTimeout, match="no TVC_STATE with SimCycle=2"):
        _session(db, dbc_path, "peer-stall", 5, stop_after=2)


def test_emulator_cli(db, tmp_path, capsys):
    fake = FakeSim(db, "peer-cli")
    fake.start()
    out = tmp_path / "rx.jsonl"
    try:
        rc = main(["--interface", "virtual", "--iface", "peer-cli", "--cycles", "12", "--step-deg", "2",
                   "--step-at", "4", "--out", str(out)])
    finally:
        fake.stop.set()
        fake.join()
        fake.bus.shutdown()
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "cycles completed: 12 of 12" in text and "E2E errors: 0, protocol anomalies: 0" in text
    lines = out.read_text().splitlines()
    assert len(lines) == 12 + 2 * 3  # TVC_STATE each cycle, EMA1/EMA2 in cycles 0, 5, 10

"""The interface goes down and comes back during a stepped run (`ip link set vcan0 down`,
then `up`): the simulator counts what it saw, keeps its model time (one period per SYNC,
none lost or repeated: every TVC_STATE after the outage carries the next SimCycle), and
resumes sending; the run ends normally with every cycle done.
"""

import subprocess
import time

import can

from tvc_peer.fc_emulator import FcEmulator
from tvc_peer.sim import SimProcess, read_summary

CYCLES = 60
DOWN_AT = 30


def profile(k):
    return (0.0, 0.0) if k < 10 else (1.0, -0.5)


def set_link(iface, state):
    subprocess.run(["ip", "link", "set", iface, state], check=True, capture_output=True, text=True)


def take_pending_errors(bus):
    """The kernel reports ENETDOWN once on every CAN socket that saw the link go down; the
    peer takes it here (the simulator counts it as a receive error)."""
    errors = 0
    while errors < 10:
        try:
            bus.recv(timeout=0)
            return errors
        except can.CanOperationError:
            errors += 1
    return errors


def test_the_run_survives_the_interface_going_down_and_up(tvc_hil_bin, vcan_iface, dbc_path, config_path,
                                                         period_s, tmp_path):
    emu = FcEmulator(vcan_iface, dbc_path, cycle_timeout=10.0)
    with emu, SimProcess(tvc_hil_bin, vcan_iface, cycles=CYCLES, period_s=period_s, outdir=tmp_path,
                         config=config_path) as sim:
        sim.start()
        emu.run(DOWN_AT, profile)
        set_link(vcan_iface, "down")
        try:
            time.sleep(1.0)
        finally:
            set_link(vcan_iface, "up")
        time.sleep(0.2)
        take_pending_errors(emu.bus)
        emu.run(CYCLES - DOWN_AT, profile, start=DOWN_AT)
        result = sim.wait(60.0)
    assert result.returncode == 0, result.describe()
    assert sorted(emu.states) == list(range(CYCLES)), "a cycle's TVC_STATE is missing"
    summary = read_summary(tmp_path)
    assert summary["cycles"] == CYCLES
    assert summary["stop_reason"] == "duration"
    assert summary["rx"]["sync"] == CYCLES and summary["rx"]["sync_gaps"] == 0, summary["rx"]
    assert summary["tx"]["frames"] == len(emu.received), (summary["tx"], len(emu.received))
    # The outage is reported: the kernel's ENETDOWN on the simulator's socket is a counted
    # receive error, not a crash or a silent gap.
    assert summary["rx"]["errors"] >= 1, summary["rx"]

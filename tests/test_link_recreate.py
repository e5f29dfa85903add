"""The interface is deleted and re-created during a stepped run (`ip link del vcan0`, `ip link
add vcan0 type vcan`, `ip link set vcan0 up`: what unplugging a USB-CAN adapter and plugging it
back, or reloading its driver, does). The kernel unbinds every socket of the old interface, the
simulator's and the peer's alike, so both must open new ones:

- the peer closes its python-can bus and opens a new one on the new interface;
- the simulator reopens its socket on the interface of the same name once it is up, and says so
  on stdout (``tvc-hil bus reopened bus=vcan0 count=1``, the contract in tvc_peer/sim.py). The
  peer sends the next SYNC only after that line, so no SYNC is lost before the simulator listens
  and none has to be sent twice: the test does not depend on how fast the VM runs.

Expected: every cycle runs once, in order (the TVC_STATEs carry SimCycle 0..N-1 with no gap or
repeat across the outage, signals.csv has t_s = (k+1)T throughout), the receive counters are
exactly those of the frames the peer sent, summary.json reports one reopening and the receive
errors the outage caused, and the command step sent after the outage is served: the TVC_STATE
pitch follows the config's closed loop from the cycle the step was sent in.
"""

import subprocess
from pathlib import Path

import numpy as np

from tvc_peer.analysis import LoopDesign
from tvc_peer.bench import BenchRun, describe_lockstep_failure
from tvc_peer.fc_emulator import TVC_STATE_ID, FcEmulator
from tvc_peer.sim import REOPENED_PREFIX, SimProcess

CYCLES = 100
GONE_AT = 50          # the interface is re-created between cycles GONE_AT-1 and GONE_AT
STEP_DEG = 2.0        # pitch command from cycle GONE_AT on (0 before)
COME_BACK_S = 120.0   # how long the peer waits for the simulator's reopen line (the VM is slow)
CURVE_TOL_DEG = 0.02  # TVC_STATE pitch against the closed-loop prediction after the step


def profile(k):
    return (0.0, 0.0) if k < GONE_AT else (STEP_DEG, 0.0)


def ip(*args):
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    assert r.returncode == 0, f"ip {' '.join(args)} failed: {r.stderr.strip()}"


def ifindex(iface):
    return int((Path("/sys/class/net") / iface / "ifindex").read_text())


def recreate(iface):
    """Delete `iface` and create a vcan of the same name, MTU and queue length (so the tests after
    this one find the interface they had), then bring it up."""
    sysfs = Path("/sys/class/net") / iface
    mtu = (sysfs / "mtu").read_text().strip()
    qlen = (sysfs / "tx_queue_len").read_text().strip()
    ip("link", "del", "dev", iface)
    ip("link", "add", "dev", iface, "mtu", mtu, "txqueuelen", qlen, "type", "vcan")
    ip("link", "set", "up", "dev", iface)


def test_the_run_survives_the_interface_being_deleted_and_recreated(tvc_hil_bin, vcan_iface, dbc_path, config,
                                                                    config_path, period_s, tmp_path):
    emu = FcEmulator(vcan_iface, dbc_path, cycle_timeout=30.0)
    # The sync timeout only bounds the wait through the outage; the lockstep does the rest.
    with emu, SimProcess(tvc_hil_bin, vcan_iface, cycles=CYCLES, period_s=period_s, outdir=tmp_path,
                         config=config_path, extra_args=["--sync-timeout", "300"]) as sim:
        sim.start()
        try:
            emu.run(GONE_AT, profile)
            old_index = ifindex(vcan_iface)
            recreate(vcan_iface)
            assert ifindex(vcan_iface) != old_index, "the interface was not re-created"
            emu.close()  # its socket went with the old interface
            reopened = sim.wait_line(REOPENED_PREFIX, COME_BACK_S)
            emu.open()
            emu.run(CYCLES - GONE_AT, profile, start=GONE_AT)
        except Exception as e:
            sim.kill()
            raise AssertionError(describe_lockstep_failure(emu, sim, e)) from e
        result = sim.wait(60.0)
    run = BenchRun(emu, result, tmp_path, CYCLES, period_s, vcan_iface)
    assert reopened == {"bus": vcan_iface, "count": "1"}, reopened

    # Every cycle once; exact receive counters; tx == what the peer received, no send errors;
    # signals.csv and timing.csv complete with t_s = (k+1)T.
    run.assert_common()
    sim_cycles = [int(r.signals["SimCycle"]) for r in emu.received if r.arbitration_id == TVC_STATE_ID]
    assert sim_cycles == list(range(CYCLES)), f"SimCycle in arrival order: {sim_cycles}"

    rx = run.summary["rx"]
    assert rx["bus_reopened"] == 1, rx
    # The outage is reported: the old socket's ENODEV (and ENETDOWN, if the loop read it before
    # the interface was unregistered) are counted receive errors.
    assert rx["errors"] >= 1, rx
    assert rx["sync"] == CYCLES and rx["sync_gaps"] == 0, rx
    assert "restarts, 1 reopened" in result.stdout, result.stdout

    # The commands after the outage are served, from the cycle they were sent in.
    cmd = np.array(run.signals["gimbal.pitch_cmd_deg"])
    assert np.all(cmd[:GONE_AT] == 0.0) and np.all(cmd[GONE_AT:] == STEP_DEG), cmd
    pitch = run.state_series("Pitch")
    assert np.max(np.abs(pitch[:GONE_AT])) <= 0.01, pitch[:GONE_AT]
    t = (np.arange(GONE_AT, CYCLES) + 1 - GONE_AT) * period_s
    predicted = STEP_DEG * LoopDesign.from_config(config, actuator=0).response([(0.0, 1.0)], t)
    error = float(np.max(np.abs(pitch[GONE_AT:] - predicted)))
    print(f"\noutage: rx.errors {rx['errors']}, reopened {rx['bus_reopened']}; pitch after it: final "
          f"{pitch[-1]:.3f} deg, max |measured - predicted| {error:.4f} deg")
    assert error <= CURVE_TOL_DEG, (f"pitch after the outage off the closed loop by {error:.4f} deg: "
                                    f"{np.round(pitch[GONE_AT:], 3)} vs {np.round(predicted, 3)}")
    assert pitch[-1] >= 0.5 * STEP_DEG, pitch[-1]

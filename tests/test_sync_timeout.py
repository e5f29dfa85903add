"""A stepped run whose SYNCs stop before --duration is reached ends on the sync timeout:
contract: exit code 3, summary.json stop_reason "sync_timeout", outputs for the cycles that ran."""

from tvc_peer.fc_emulator import FcEmulator, step_profile
from tvc_peer.sim import SimProcess, read_signals_csv, read_summary

PLANNED, SENT = 50, 5


def test_stepped_run_stops_on_sync_timeout(tvc_hil_bin, vcan_iface, dbc_path, config_path, period_s, tmp_path):
    out = tmp_path / "out"
    with FcEmulator(vcan_iface, dbc_path) as emu, \
            SimProcess(tvc_hil_bin, vcan_iface, cycles=PLANNED, period_s=period_s, outdir=out,
                       config=config_path, extra_args=["--sync-timeout", "1"]) as sim:
        sim.start()
        emu.run(SENT, step_profile(1.0, step_at=2))
        result = sim.wait(timeout=60)
    emu.assert_clean()
    assert result.returncode == 3, f"contract: exit 3 after a sync timeout with --duration; {result.describe()}"
    summary = read_summary(out)
    assert summary.get("stop_reason") == "sync_timeout", summary
    assert summary.get("cycles") == SENT, summary
    assert read_signals_csv(out)["cycle"] == list(range(SENT))

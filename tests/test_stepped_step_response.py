"""Issue 2 acceptance: a 2 deg pitch step in stepped mode, compared with the closed loop the
config prescribes.

The emulator commands 0 deg for 50 cycles, then pitch 2 deg / yaw 0 every cycle, ~1.5 s at the
config's period. Expectations come only from the config and the contract:

- prediction: X/Xc = ((w^2 + 2 z w p) s + w^2 p) / ((s^2 + 2 z w s + w^2)(s + p)) with w, z and
  p = third_pole_ratio * w of actuator[0].controller (scipy), final value = the command;
- time axis: the command sent before SYNC k0 acts from model time k0*T; TVC_STATE of cycle k
  carries the state at (k+1)*T, so sample k is the response at t = (k + 1 - k0) * T after the step.
"""

import numpy as np

from tvc_peer.analysis import LoopDesign, step_figures
from tvc_peer.fc_emulator import step_profile

STEP_AT = 50
CYCLES = 1500
STEP_DEG = 2.0
BAND = 0.02             # final value and settling band, fraction of the step
RISE_TOL = 0.05         # rise time, relative
OVERSHOOT_TOL_PP = 1.0  # overshoot, percentage points
YAW_TOL_DEG = 0.01
SETTLE_MARGIN = 1.10    # in band from 1.1 x the predicted settling time on


def test_stepped_step_response(bench, config, period_s):
    design = LoopDesign.from_config(config, actuator=0)
    run = bench(CYCLES, step_profile(STEP_DEG, STEP_AT, 0.0))
    run.assert_common()

    T = period_s
    pitch = run.state_series("Pitch")
    yaw = run.state_series("Yaw")
    k = np.arange(CYCLES)
    t = (k + 1 - STEP_AT) * T          # time since the step of each TVC_STATE sample
    after = k >= STEP_AT - 1           # from the sample at the step instant (t = 0) on

    final_meas = float(np.mean(pitch[-50:]))
    meas = step_figures(t[after], pitch[after], initial=float(pitch[STEP_AT - 1]), final=final_meas)

    # prediction at the same sample instants (what an ideal 1/T-sampled measurement shows),
    # and on a fine grid for reference
    y_pred = STEP_DEG * design.response([(0.0, 1.0)], t[after])
    pred = step_figures(t[after], y_pred, initial=0.0, final=STEP_DEG)
    t_fine, y_fine = design.step(float(t[-1]))
    pred_fine = step_figures(t_fine, STEP_DEG * y_fine, 0.0, STEP_DEG)
    curve_err = float(np.max(np.abs(pitch[after] - y_pred)))

    rise_err = meas.rise_time / pred.rise_time - 1.0
    os_err = meas.overshoot_pct - pred.overshoot_pct
    band = BAND * STEP_DEG
    settle_from = SETTLE_MARGIN * pred.settling_time
    late = t >= settle_from
    worst_late = float(np.max(np.abs(pitch[late] - STEP_DEG)))
    report = (
        f"\nconfig: w={design.w} rad/s, z={design.z}, p={design.p} rad/s, T={T} s\n"
        f"predicted (sampled): {pred.text()}, t10 {pred.t10 * 1e3:.2f} ms\n"
        f"predicted (continuous): {pred_fine.text()}\n"
        f"measured:  {meas.text()}, t10 {meas.t10 * 1e3:.2f} ms\n"
        f"rise time error {rise_err * 100:+.2f} % (tol {RISE_TOL * 100:.0f} %), "
        f"overshoot error {os_err:+.2f} pp (tol {OVERSHOOT_TOL_PP} pp), "
        f"final {final_meas:.4f} deg (target {STEP_DEG} +/- {band}), "
        f"max |pitch - 2| after {settle_from * 1e3:.0f} ms: {worst_late:.4f} deg, "
        f"max |yaw| {np.max(np.abs(yaw)):.4f} deg, "
        f"max |measured - predicted| {curve_err:.4f} deg"
    )
    print(report)

    assert np.max(np.abs(pitch[:STEP_AT])) <= YAW_TOL_DEG, f"pitch moved before the step{report}"
    assert abs(final_meas - STEP_DEG) <= band, f"final value off by more than 2 %{report}"
    assert abs(pitch[-1] - STEP_DEG) <= band, f"last sample outside the 2 % band{report}"
    assert worst_late <= band, f"pitch left the 2 % band after the settling time{report}"
    assert abs(rise_err) <= RISE_TOL, f"rise time (10-90 %) off by more than 5 %{report}"
    assert abs(os_err) <= OVERSHOOT_TOL_PP, f"overshoot off by more than 1 pp{report}"
    # the timing convention: a one-period slip (command acting a cycle late or early, or the
    # state of another instant in TVC_STATE) moves the whole response by T
    assert abs(meas.t10 - pred.t10) <= 0.5 * T, f"response shifted in time by about a period{report}"
    assert np.max(np.abs(yaw)) <= YAW_TOL_DEG, f"yaw moved with a pure pitch command{report}"

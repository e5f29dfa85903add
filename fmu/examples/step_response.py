"""FMPy example (docs/fmu.md): a 1 deg pitch step on the tvc-hil stand FMU.

    .venv/bin/python fmu/examples/step_response.py target/fmu/tvc_stand.fmu [OUT.csv]

Simulates 1 s with the FMU's own communication step (the bench period, 1 ms), the pitch
command stepping from 0 to 1 deg at 0.1 s, and prints the response: the true pitch at the end,
its overshoot and the 2 % settling time. With OUT.csv it writes the trajectory too.
"""

import sys

import numpy as np
from fmpy import simulate_fmu, write_csv


def main() -> int:
    if len(sys.argv) not in (2, 3):
        print(__doc__, file=sys.stderr)
        return 2
    fmu = sys.argv[1]
    step_time_s, step_deg, stop_s, period_s = 0.1, 1.0, 1.0, 1e-3
    # The command as a table: the jump half a period before 0.1 s, so that the cycle that
    # starts at 0.1 s is the first with 1 deg (FMPy holds the value between the rows' times).
    jump = step_time_s - period_s / 2
    command = np.array(
        [(0.0, 0.0), (jump, 0.0), (jump, step_deg), (stop_s, step_deg)],
        dtype=[("time", float), ("pitch_cmd_deg", float)],
    )
    result = simulate_fmu(
        fmu,
        stop_time=stop_s,
        step_size=period_s,
        output_interval=period_s,
        input=command,
        apply_default_start_values=False,
        output=["gimbal.pitch_cmd_deg", "gimbal.pitch_true_deg", "ema1.stroke_true_mm", "ema1.current_a"],
    )
    t, pitch = result["time"], result["gimbal.pitch_true_deg"]
    after = t >= step_time_s
    overshoot = (pitch[after].max() - step_deg) / step_deg
    outside = np.nonzero(after & (np.abs(pitch - step_deg) > 0.02 * step_deg))[0]
    settling_s = t[outside[-1] + 1] - step_time_s if len(outside) else 0.0
    print(f"final pitch {pitch[-1]:.6f} deg, overshoot {100 * overshoot:.2f} %, 2 % settling {settling_s:.3f} s")
    if len(sys.argv) == 3:
        write_csv(sys.argv[2], result)
    return 0


if __name__ == "__main__":
    sys.exit(main())

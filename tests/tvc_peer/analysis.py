"""Step-response figures, and the closed-loop prediction computed from the config with scipy.

Closed loop of each actuator (P motor-speed loop inside a PI stroke loop, gains placed from
natural frequency w, damping ratio z and third pole p = third_pole_ratio * w):

    X/Xc = ((w^2 + 2 z w p) s + w^2 p) / ((s^2 + 2 z w s + w^2)(s + p))

For small angles the TVC angle follows the same transfer function (angle ~ stroke / lever arm).
The same figure functions are applied to the measured samples and to the prediction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
from scipy.linalg import expm  # scipy.signal would do too, but costs ~30 s more to import in the VM


@dataclass(frozen=True)
class LoopDesign:
    w: float  # natural frequency, rad/s
    z: float  # damping ratio
    p: float  # third pole, rad/s

    @classmethod
    def from_config(cls, config: dict, actuator: int = 0) -> "LoopDesign":
        c = config["actuator"][actuator]["controller"]
        w = float(c["natural_frequency_rad_s"])
        return cls(w, float(c["damping_ratio"]), float(c["third_pole_ratio"]) * w)

    def transfer_function(self) -> Tuple[np.ndarray, np.ndarray]:
        """(num, den), highest power first."""
        w, z, p = self.w, self.z, self.p
        num = np.array([w * w + 2 * z * w * p, w * w * p])
        den = np.polymul([1.0, 2 * z * w, w * w], [1.0, p])
        return num, den

    def state_space(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) in controllable canonical form of the strictly proper transfer function."""
        num, den = self.transfer_function()
        den = den / den[0]
        n = len(den) - 1
        A = np.zeros((n, n))
        A[0, :] = -den[1:]
        A[1:, :-1] = np.eye(n - 1)
        B = np.zeros(n)
        B[0] = 1.0
        C = np.zeros(n)
        C[n - len(num):] = num / 1.0
        return A, B, C

    def step_at(self, t) -> np.ndarray:
        """Unit step response at the times `t` (0 for t <= 0), exact: x(t) is the last column of
        expm([[A, B], [0, 0]] t) (batched over t)."""
        t = np.asarray(t, dtype=float)
        A, B, C = self.state_space()
        n = len(B)
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n] = B
        tp = np.clip(t.ravel(), 0.0, None)
        x = expm(M[None, :, :] * tp[:, None, None])[:, :n, n]
        return (x @ C).reshape(t.shape)

    def step_on_grid(self, dt: float, n: int) -> np.ndarray:
        """Unit step response at t = 0, dt, ..., n*dt: the exact discretisation
        x[k+1] = Ad x[k] + Bd (Ad, Bd from one expm) stepped n times. Much cheaper than
        `step_at` for many points (an expm per point is slow under the VM's emulation)."""
        A, B, C = self.state_space()
        m = len(B)
        M = np.zeros((m + 1, m + 1))
        M[:m, :m] = A
        M[:m, m] = B
        E = expm(M * dt)
        Ad, Bd = E[:m, :m], E[:m, m]
        out = np.empty(n + 1)
        x = np.zeros(m)
        out[0] = 0.0
        for k in range(1, n + 1):
            x = Ad @ x + Bd
            out[k] = C @ x
        return out

    def step(self, t_end: float, dt: float = 1e-4) -> Tuple[np.ndarray, np.ndarray]:
        """Unit step response on the grid 0, dt, ..., t_end."""
        n = int(round(t_end / dt))
        return np.arange(n + 1) * dt, self.step_on_grid(dt, n)

    def response(self, changes: Sequence[Tuple[float, float]], t_eval) -> np.ndarray:
        """Response to a piecewise-constant command from rest: `changes` = [(t_i, value_i), ...]
        in time order (value_i holds from t_i on), by superposition of step responses.
        When `t_eval` is a uniform grid on which every t_i lies, one grid step response is
        shifted for each change; otherwise each point is computed with `step_at`."""
        t_eval = np.asarray(t_eval, dtype=float)
        step_fn = self.step_at
        if t_eval.ndim == 1 and len(t_eval) > 2:
            dt = float(t_eval[1] - t_eval[0])
            idx = (t_eval - t_eval[0]) / dt
            shifts = [(t_i - t_eval[0]) / dt for t_i, _ in changes]
            aligned = (dt > 0 and np.allclose(idx, np.round(idx), atol=1e-6)
                       and all(abs(s - round(s)) < 1e-6 for s in shifts))
            if aligned:
                lo = int(min(0, min(round(s) for s in shifts)))
                n = int(round(idx[-1])) - lo
                grid = self.step_on_grid(dt, n)

                def step_fn(tau, grid=grid, dt=dt):
                    k = np.round(tau / dt).astype(int)
                    return np.where(k > 0, grid[np.clip(k, 0, len(grid) - 1)], 0.0)
        out = np.zeros_like(t_eval)
        previous = 0.0
        for t_i, value in changes:
            out += (value - previous) * step_fn(t_eval - t_i)
            previous = value
        return out


@dataclass(frozen=True)
class StepFigures:
    initial: float
    final: float
    t10: float
    t90: float
    rise_time: float
    peak: float
    overshoot_pct: float
    settling_time: float  # 2 % band around the final value

    def text(self) -> str:
        return (f"rise time (10-90 %) {self.rise_time * 1e3:.2f} ms, overshoot {self.overshoot_pct:.2f} %, "
                f"peak {self.peak:.4f}, final {self.final:.4f}, settling (2 %) {self.settling_time * 1e3:.1f} ms")


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time the (rising) response reaches `level`, linearly interpolated between samples."""
    idx = np.nonzero(y >= level)[0]
    if len(idx) == 0:
        raise ValueError(f"response never reaches {level}")
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    """Time after which |y - target| <= band for good (interpolated entry into the band);
    inf when the last sample is outside."""
    err = np.abs(y - target)
    outside = np.nonzero(err > band)[0]
    if len(outside) == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == len(t) - 1:
        return float("inf")
    return float(t[i] + (err[i] - band) / (err[i] - err[i + 1]) * (t[i + 1] - t[i]))


def step_figures(t, y, initial: float, final: float, band_frac: float = 0.02) -> StepFigures:
    """Figures of a rising step response from `initial` to `final`."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    amp = final - initial
    t10 = _first_crossing(t, y, initial + 0.1 * amp)
    t90 = _first_crossing(t, y, initial + 0.9 * amp)
    peak = float(y.max())
    return StepFigures(
        initial=initial, final=final, t10=t10, t90=t90, rise_time=t90 - t10, peak=peak,
        overshoot_pct=(peak - final) / amp * 100.0,
        settling_time=settling_time(t, y, final, band_frac * abs(amp)),
    )

"""The run report renders in a real browser: headless Chromium loads report.html from a synthetic
run directory (docs/run-directory.md), its DOM holds one SVG per plot with drawn lines, and its
screenshot shows those lines in the plot colours, band after band down the page.

Needs no vcan. Run: .venv/bin/python -m pytest -v tests/host (see conftest.py for the environment).
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import zlib
from html.parser import HTMLParser
from pathlib import Path

import numpy as np

# The report's colours (report/src/plot.rs): first series, second series, cyclictest.
BLUE = (31, 119, 180)
RED = (214, 39, 40)
ORANGE = (255, 127, 14)
WARN_BACKGROUND = (255, 238, 238)  # #fee, the real-time warning box

# 3 latency histograms (wake-up with cyclictest overlaid, compute, RX-to-TX) + 4 signal plots.
EXPECTED_PLOTS = 7
CONFIG = "# limits: 0 < stroke && stroke > -1\n[loop]\nperiod_s = 0.001\n"
RT_WARNING = "SCHED_FIFO priority 80 refused: run as root or raise RLIMIT_RTPRIO"
WINDOW = (1200, 5000)


def buckets(centre_ns: float, spread_ns: float, n: int, step_ns: int) -> list[list[int]]:
    """A bell of about n samples in buckets of step_ns, increasing values (as HDR dumps them)."""
    out = []
    half = int(4 * spread_ns / step_ns)
    for k in range(-half, half + 1):
        count = round(n * math.exp(-0.5 * (k * step_ns / spread_ns) ** 2) * step_ns / (spread_ns * 2.5066))
        if count > 0:
            out.append([int(centre_ns + k * step_ns), count])
    return out


def record(bs: list[list[int]]) -> dict:
    count = sum(c for _, c in bs)
    avg = sum(v * c for v, c in bs) / count if count else 0.0
    return {"count": count, "min": bs[0][0] if bs else 0, "avg": avg, "p50": 0, "p99": 0, "p999": 0,
            "max": bs[-1][0] if bs else 0}


def write_run_dir(d: Path) -> None:
    wake = buckets(25_000, 4_000, 20_000, 250) + [[150_000, 3], [400_000, 1]]
    compute = buckets(6_000, 900, 20_000, 8)
    rx_to_tx = buckets(450_000, 30_000, 2_000, 2_000)
    tvc_cmd = buckets(10_000_000, 20_000, 2_000, 1_000)
    hist = {"wake_latency_ns": wake, "compute_ns": compute, "rx_to_tx_ns": rx_to_tx,
            "inter_arrival_ns": {"TVC_CMD": tvc_cmd}}
    summary = {
        "cycles": 20_000, "clock": "realtime", "bus": "loopback", "period_s": 0.001, "substeps": 10,
        "stop_reason": "duration",
        "timing": {"wake_latency_ns": record(wake), "compute_ns": record(compute), "rx_to_tx_ns": record(rx_to_tx),
                   "inter_arrival_ns": {"TVC_CMD": record(tvc_cmd)}, "overruns": 0, "skipped_cycles": 0,
                   "overrun_policy": "skip", "last_overrun_cause": None},
        "rt": {"requested": {"priority": 80, "cpu": 1, "lock_memory": True, "busy_wait_us": 0},
               "obtained": {"policy": "SCHED_OTHER", "priority": 0, "cpu": 1, "memory_locked": True,
                            "stack_prefaulted_bytes": 524288},
               "warnings": [RT_WARNING]},
        "machine": {"kernel_release": "6.1.0-rt", "kernel_version": "#1 SMP PREEMPT_RT", "preempt_rt": True,
                    "cpu_model": "Test CPU", "cpus": 2, "governor": "performance", "hostname": "bench"},
        "log": {"dropped": 0},
    }
    ct_hist = [[us, max(1, round(20_000 * math.exp(-0.5 * ((us - 20) / 3) ** 2) / 7.52))] for us in range(12, 30)]
    ct_hist.append([90, 1])
    ct_count = sum(c for _, c in ct_hist)
    cyclictest = {
        "available": True, "command": "cyclictest -m -t1 -p 80 -i 1000 -D 20 -h 10000 -q -a 1",
        "period_us": 1000, "priority": 80, "duration_s": 20, "cpu": 1,
        "latency_us": {"count": ct_count, "min": 12, "avg": 20.0, "p50": 20, "p99": 26, "p999": 28, "max": 90},
        "histogram_us": ct_hist, "overflows": 0, "error": None,
    }
    columns = ["gimbal.pitch_cmd_deg", "gimbal.yaw_cmd_deg", "gimbal.pitch_meas_deg", "gimbal.yaw_meas_deg", "ema1.stroke_true_mm", "ema2.stroke_true_mm",
               "ema1.motor_torque_n_m", "ema2.motor_torque_n_m"]
    lines = ["cycle,t_s," + ",".join(columns)]
    for k in range(5000):
        t = (k + 1) * 0.001
        cmd_p = 1.0 if t >= 0.5 else 0.0
        cmd_y = -1.0 if t >= 2.0 else 0.0
        act_p = cmd_p * (1 - math.exp(-max(t - 0.5, 0) / 0.05))
        act_y = cmd_y * (1 - math.exp(-max(t - 2.0, 0) / 0.05))
        values = [cmd_p, cmd_y, act_p, act_y, 7.8 * act_p, -7.8 * act_y, 3 * math.sin(40 * t), 2 * math.cos(40 * t)]
        lines.append(f"{k},{t:.3f}," + ",".join(f"{v:.6g}" for v in values))
    (d / "summary.json").write_text(json.dumps(summary, indent=1))
    (d / "histograms.json").write_text(json.dumps(hist))
    (d / "cyclictest.json").write_text(json.dumps(cyclictest, indent=1))
    (d / "signals.csv").write_text("\n".join(lines) + "\n")
    (d / "config.toml").write_text(CONFIG)


def chromium_cmd(chromium: str, profile: Path, *args: str) -> list[str]:
    return [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--hide-scrollbars", f"--user-data-dir={profile}", *args]


class SvgCensus(HTMLParser):
    """Per <svg>: how many data lines it has (polylines/paths of 10 points or more: axes and
    ticks are 2-point polylines); plus page facts."""

    def __init__(self) -> None:
        super().__init__()
        self.svgs: list[int] = []
        self.depth = 0
        self.scripts = 0
        self.pre_text: list[str] = []
        self.in_pre = False
        self.warn_sections = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "svg":
            if self.depth == 0:
                self.svgs.append(0)
            self.depth += 1
        elif tag in ("polyline", "path") and self.depth:
            coords = a.get("points") or a.get("d") or ""
            if len(coords.replace(",", " ").split()) >= 20:
                self.svgs[-1] += 1
        elif tag == "script":
            self.scripts += 1
        elif tag == "pre":
            self.in_pre = True
        elif tag == "section" and "warn" in (a.get("class") or "").split():
            self.warn_sections += 1

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag == "svg":
            self.depth -= 1

    def handle_endtag(self, tag):
        if tag == "svg":
            self.depth -= 1
        elif tag == "pre":
            self.in_pre = False

    def handle_data(self, data):
        if self.in_pre:
            self.pre_text.append(data)


def png_rgb(path: Path) -> np.ndarray:
    """Decode an 8-bit RGB/RGBA non-interlaced PNG (what Chromium writes) to an h x w x 3 array."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, [], None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
    assert header is not None, "PNG without IHDR"
    w, h, depth, colour, _, _, interlace = header
    assert depth == 8 and colour in (2, 6) and interlace == 0, f"unexpected PNG format {header}"
    bpp = 3 if colour == 2 else 4
    stride = w * bpp
    raw = zlib.decompress(b"".join(idat))
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for y in range(h):
        kind = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1)
        if kind == 0:
            cur = line.copy()
        elif kind == 1:  # Sub: running sum along the row, per channel, modulo 256
            cur = np.cumsum(line.reshape(w, bpp), axis=0, dtype=np.uint8).reshape(stride)
        elif kind == 2:  # Up
            cur = line + prev
        elif kind in (3, 4):  # Average, Paeth: byte by byte
            row, up = bytearray(line.tobytes()), prev.tobytes()
            for i in range(stride):
                a = row[i - bpp] if i >= bpp else 0
                b = up[i]
                if kind == 3:
                    row[i] = (row[i] + ((a + b) >> 1)) & 255
                    continue
                c = up[i - bpp] if i >= bpp else 0
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                row[i] = (row[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
            cur = np.frombuffer(bytes(row), dtype=np.uint8)
        else:
            raise AssertionError(f"PNG row {y}: unknown filter {kind}")
        out[y] = cur
        prev = out[y]
    return out.reshape(h, w, bpp)[:, :, :3]


def colour_mask(img: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 8) -> np.ndarray:
    return (np.abs(img.astype(np.int16) - np.array(rgb, dtype=np.int16)).max(axis=2) <= tolerance)


def bands(mask: np.ndarray, gap: int = 60) -> list[tuple[int, int]]:
    """Runs of screenshot rows holding the colour, split where more than `gap` rows lack it."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(rows) > gap)
    starts = np.concatenate(([rows[0]], rows[cuts + 1]))
    ends = np.concatenate((rows[cuts], [rows[-1]]))
    return list(zip(starts.tolist(), ends.tolist()))


def test_report_renders_its_plots_in_chromium(tmp_path, chromium, tvc_hil_bin):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    write_run_dir(run_dir)
    done = subprocess.run([str(tvc_hil_bin), "report", str(run_dir)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads((run_dir / "report.json").read_text())
    assert report["comparison"]["p99_ratio"] is not None
    url = (run_dir / "report.html").resolve().as_uri()

    dom = subprocess.run(chromium_cmd(chromium, tmp_path / "profile-dom", "--dump-dom", url),
                         capture_output=True, text=True, timeout=180)
    assert dom.returncode == 0, dom.stderr[-3000:]
    census = SvgCensus()
    census.feed(dom.stdout)
    assert len(census.svgs) == EXPECTED_PLOTS, f"svg elements in the DOM: {census.svgs}"
    # The wake-up histogram: the loop's line and cyclictest's; every other plot: at least one.
    assert census.svgs[0] == 2, f"data lines per svg: {census.svgs}"
    assert all(lines >= 1 for lines in census.svgs), f"data lines per svg: {census.svgs}"
    assert census.scripts == 0
    assert census.warn_sections == 1, "the real-time warning is not shown"
    assert CONFIG in "".join(census.pre_text), "the configuration is not shown verbatim"

    png = tmp_path / "report.png"
    shot = subprocess.run(chromium_cmd(chromium, tmp_path / "profile-shot", f"--screenshot={png}",
                                       f"--window-size={WINDOW[0]},{WINDOW[1]}", url),
                          capture_output=True, text=True, timeout=180)
    assert shot.returncode == 0 and png.is_file(), shot.stderr[-3000:]
    img = png_rgb(png)
    assert img.shape[:2] == (WINDOW[1], WINDOW[0])
    # Every plot draws its first series in blue: one band of blue rows per plot, each with a
    # line's worth of pixels, not a stray legend swatch.
    blue = colour_mask(img, BLUE)
    blue_bands = bands(blue)
    assert len(blue_bands) == EXPECTED_PLOTS, f"blue bands (plots drawn): {blue_bands}"
    for top, bottom in blue_bands:
        assert blue[top:bottom + 1].sum() > 300, f"plot at rows {top}..{bottom} is nearly blank"
    # The second series of the signal plots, cyclictest's line over the wake-up histogram
    # (in the first plot's band), and the red warning box above the plots.
    assert colour_mask(img, RED).sum() > 1000
    orange_rows = np.flatnonzero(colour_mask(img, ORANGE).any(axis=1))
    assert orange_rows.size > 20, "cyclictest's histogram is not drawn"
    top, bottom = blue_bands[0]
    # (a few rows of slack: where both lines run along the axis, the orange one covers the blue)
    assert top - 5 <= orange_rows.min() and orange_rows.max() <= bottom + 5, \
        f"cyclictest's line (rows {orange_rows.min()}..{orange_rows.max()}) is outside the wake-up plot {blue_bands[0]}"
    warn_rows = np.flatnonzero(colour_mask(img, WARN_BACKGROUND, 2).sum(axis=1) > 200)
    assert warn_rows.size > 0 and warn_rows.max() < top, "no warning box above the plots"

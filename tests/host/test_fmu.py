"""The FMI 3.0 co-simulation FMUs (docs/fmu.md) checked with FMPy, an independent importer:
the model descriptions validate; `simulate_fmu` of the stand-in's step commands gives the very
trajectory of the native `tvc-hil run --clock stepped` (same bench code, same substeps) to 1e-9
relative; instances in one process are independent and identical; reset starts over; a bad
parameter fails initialization with a message through the FMU's logger, the host goes on.

Environment: TVC_FMU_DIR, the directory with tvc_stand.fmu and tvc_vehicle.fmu (default
target/fmu; `cargo run --release -p tvc-fmu -- fmu` writes them); TVC_HIL_BIN as for the other
host tests.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

PERIOD_S = 1e-3


@pytest.fixture(scope="session")
def fmu_dir(repo_root) -> Path:
    path = Path(os.environ.get("TVC_FMU_DIR") or repo_root / "target" / "fmu")
    for name in ("tvc_stand.fmu", "tvc_vehicle.fmu"):
        if not (path / name).is_file():
            pytest.fail(f"{path / name} is missing: build it (cargo run --release -p tvc-fmu -- fmu) "
                        "or set TVC_FMU_DIR", pytrace=False)
    return path


@pytest.mark.parametrize("name", ["tvc_stand", "tvc_vehicle"])
def test_validate_no_problems(fmu_dir, name):
    """FMPy's checks of the archive and its model description (schema, causality and
    variability, start values, units) find nothing, and the variables carry units."""
    fmu = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["pitch_cmd_deg"].causality == "input" and by_name["pitch_cmd_deg"].unit == "deg"
    assert by_name["ema1.stroke_true_mm"].unit == "mm"
    assert by_name["ema1.force_true_n"].unit == "N"
    assert by_name["ema1.motor_level"].causality == "structuralParameter"
    units = {u.name: u for u in md.unitDefinitions}
    assert units["deg"].baseUnit.rad == 1 and units["deg"].baseUnit.factor == pytest.approx(np.pi / 180)
    if name == "tvc_vehicle":
        assert by_name["vehicle.quat_w"].causality == "output"
        assert by_name["vehicle.position_x_m"].unit == "m"


def command_table(steps, stop_s):
    """The stand-in's `[t, pitch, yaw]` steps as an FMPy input: each jump half a period before
    its time, so that the cycle starting at t is the first with it (the stand-in sends
    command_at(k T) before cycle k)."""
    rows = [(0.0, 0.0, 0.0)]
    for t, pitch, yaw in steps:
        if t <= 0:
            rows = [(0.0, pitch, yaw)]
            continue
        rows.append((t - PERIOD_S / 2, rows[-1][1], rows[-1][2]))
        rows.append((t - PERIOD_S / 2, pitch, yaw))
    rows.append((stop_s + 1.0, rows[-1][1], rows[-1][2]))
    return np.array(rows, dtype=[("time", float), ("pitch_cmd_deg", float), ("yaw_cmd_deg", float)])


def native_run(tvc_hil_bin, config, duration_s, out):
    subprocess.run([str(tvc_hil_bin), "run", "--config", str(config), "--clock", "stepped",
                    "--duration", str(duration_s), "--out", str(out)], check=True, capture_output=True)
    return np.genfromtxt(out / "signals.csv", delimiter=",", names=True, deletechars="")


def compare(native, result):
    """Per common column: the largest |FMU - native| over the largest |native|."""
    row = {round(t / PERIOD_S): i for i, t in enumerate(result["time"])}
    picks = np.array([row[round(t / PERIOD_S)] for t in native["t_s"]])
    errors = {}
    for name in native.dtype.names:
        if name in ("cycle", "t_s") or name not in result.dtype.names:
            continue
        a, b = native[name], result[name][picks]
        errors[name] = float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))
    return errors


@pytest.mark.parametrize(("fmu_name", "config", "duration_s", "steps"), [
    ("tvc_stand", "callisto.toml", 1.2, None),
    ("tvc_stand", "callisto-hifi.toml", 1.2, None),
    # The flight's stand-in holds 0: a step of its own, in a copy of the configuration.
    ("tvc_vehicle", "callisto-flight.toml", 0.6, [[0.0, 0.0, 0.0], [0.1, 1.0, 0.0], [0.4, 1.0, -0.5]]),
])
def test_simulate_equals_native_run(fmu_dir, tvc_hil_bin, repo_root, tmp_path, fmu_name, config, duration_s, steps):
    config = repo_root / "configs" / config
    if steps is not None:
        # (The flight configuration names no file by a relative path: the copy may move.)
        text = config.read_text().replace("steps = [[0.0, 0.0, 0.0]]", f"steps = {steps}")
        assert text != config.read_text()
        config = tmp_path / config.name
        config.write_text(text)
    steps = tomllib.loads(config.read_text())["standin"]["steps"]
    native = native_run(tvc_hil_bin, config, duration_s, tmp_path / "native")
    result = simulate_fmu(str(fmu_dir / f"{fmu_name}.fmu"), stop_time=duration_s, step_size=PERIOD_S,
                          output_interval=PERIOD_S, input=command_table(steps, duration_s),
                          start_values={"config_file": str(config)})
    errors = compare(native, result)
    print(f"{fmu_name} {config.name}: {len(errors)} columns, worst relative difference {max(errors.values()):.3e}")
    assert len(errors) >= (18 if fmu_name == "tvc_stand" else 30), sorted(errors)
    # The step moved the gimbal (a comparison of zeros would prove nothing).
    assert np.max(np.abs(native["gimbal.pitch_meas_deg"])) > 0.5
    worst = max(errors, key=errors.get)
    assert errors[worst] <= 1e-9, f"{worst}: {errors[worst]:.3e} relative"


class Instance:
    """One FMU instance through FMPy's low-level API, its log captured."""

    def __init__(self, fmu_path: Path, name: str, unzipdir: str | None = None):
        self.md = read_model_description(str(fmu_path))
        self.unzipdir = unzipdir or extract(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def log(_env, status, _category, message):
            self.messages.append((status, message.decode()))

        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(logMessage=log)

    def start(self):
        self.slave.enterInitializationMode(startTime=0.0)
        self.slave.exitInitializationMode()

    def step(self, k, pitch_deg, names):
        self.slave.setFloat64([self.vr["pitch_cmd_deg"]], [pitch_deg])
        self.slave.doStep(k * PERIOD_S, PERIOD_S)
        return self.slave.getFloat64([self.vr[n] for n in names])

    def free(self):
        self.slave.freeInstance()


OUT = ["gimbal.pitch_true_deg", "ema1.stroke_true_mm", "ema1.current_a", "ema2.stroke_true_mm"]


def test_instances_in_one_process_are_independent_and_identical(fmu_dir):
    """Three instances of the stand FMU in one process, stepped interleaved: the two given the
    same commands agree exactly, and the third's other command does not disturb them."""
    fmu = fmu_dir / "tvc_stand.fmu"
    a = Instance(fmu, "a")
    b = Instance(fmu, "b", a.unzipdir)
    c = Instance(fmu, "c", a.unzipdir)
    for inst in (a, b, c):
        inst.start()
    ra, rb, rc = [], [], []
    for k in range(300):
        ra.append(a.step(k, 1.0, OUT))
        rc.append(c.step(k, -2.0 if k >= 50 else 0.0, OUT))
        rb.append(b.step(k, 1.0, OUT))
    for inst in (a, b, c):
        inst.free()
    assert ra == rb
    assert ra[-1][0] > 0.5 and rc[-1][0] < -0.5
    # Alone in the process it runs the same.
    solo = Instance(fmu, "solo", a.unzipdir)
    solo.start()
    assert [solo.step(k, 1.0, OUT) for k in range(300)] == ra
    solo.free()


def test_reset_starts_over(fmu_dir):
    """fmi3Reset puts every variable back to its start: the same steps give the same run."""
    inst = Instance(fmu_dir / "tvc_stand.fmu", "r")
    runs = []
    for _ in range(2):
        inst.start()
        runs.append([inst.step(k, 1.0, OUT) for k in range(200)])
        inst.slave.reset()
    inst.free()
    assert runs[0] == runs[1] and runs[0][-1][0] > 0.5


@pytest.mark.parametrize(("settings", "expect"), [
    # An unknown level.
    ([("ema1.motor_level", 7)], "motor.level"),
    ([("ema2.transmission_level", 0)], "transmission.level"),
    # Incompatible levels: the 3/3/6 configuration's PDE level 3 cannot drive a level 1 motor.
    ([("config_file", "HIFI"), ("ema1.motor_level", 1)], "PDE level 3 cannot drive motor level 1"),
    # A level that needs keys the configuration lacks.
    ([("ema1.pde_level", 3)], "is required by level 3"),
    ([("config_toml", "[loop\nperiod_s = 1")], "config_toml"),
    ([("config_toml", "DEFAULT_NEGATIVE_PERIOD")], "loop.period_s"),
    ([("config_file", "/nonexistent/tvc.toml")], "/nonexistent/tvc.toml"),
    ([("stand.nozzle.mass_kg", -100.0)], "mass_kg"),
])
def test_bad_parameter_fails_initialization_with_a_logged_message(fmu_dir, repo_root, settings, expect):
    """fmi3EnterInitializationMode fails (fmi3Error, no abort: this process goes on) with the
    configuration's own message through the FMU's logger."""
    inst = Instance(fmu_dir / "tvc_stand.fmu", "bad")
    for name, value in settings:
        vr = inst.vr[name]
        if value == "HIFI":
            value = str(repo_root / "configs" / "callisto-hifi.toml")
        if value == "DEFAULT_NEGATIVE_PERIOD":
            value = (repo_root / "configs" / "callisto.toml").read_text().replace("period_s = 0.001", "period_s = -1.0")
        if isinstance(value, str):
            inst.slave.setString([vr], [value])
        elif isinstance(value, int):
            inst.slave.setInt32([vr], [value])
        else:
            inst.slave.setFloat64([vr], [value])
    with pytest.raises(FMICallException):
        inst.slave.enterInitializationMode(startTime=0.0)
    inst.free()
    errors = [m for status, m in inst.messages if status >= 3]
    assert errors, inst.messages
    assert "fmi3EnterInitializationMode" in errors[0] and expect in errors[0], errors[0]


def test_unknown_instantiation_token_is_refused_with_a_message(fmu_dir):
    md = read_model_description(str(fmu_dir / "tvc_stand.fmu"))
    messages = []
    slave = FMU3Slave(guid="{not-ours}", unzipDirectory=extract(str(fmu_dir / "tvc_stand.fmu")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(logMessage=lambda _e, s, _c, m: messages.append((s, m.decode())))
    assert messages and "instantiation token" in messages[0][1]


def test_fmpy_example_runs(fmu_dir, repo_root, tmp_path):
    """The example of docs/fmu.md runs, and its 1 deg step settles on the command (the EMA
    controller's integral action leaves no steady error) and starts at 0.1 s, not before."""
    out = tmp_path / "step.csv"
    run = subprocess.run([sys.executable, str(repo_root / "fmu" / "examples" / "step_response.py"),
                          str(fmu_dir / "tvc_stand.fmu"), str(out)], capture_output=True, text=True, check=True)
    assert "final pitch" in run.stdout
    data = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    assert data["gimbal.pitch_true_deg"][-1] == pytest.approx(1.0, abs=1e-3)
    assert np.all(data["gimbal.pitch_true_deg"][data["time"] <= 0.1] == 0.0)


def test_reference_fmus_importer_gives_the_same_trajectory(fmu_dir, repo_root, tmp_path):
    """A second, independent importer: a C master on the Modelica Reference-FMUs' import layer
    (tests/fmi-import) runs the stand FMU's 1 deg step; FMPy's simulate_fmu of the same command
    gives the same trajectory (same cycles, same inputs) to 1e-9 relative."""
    cc = shutil.which("cc")
    assert cc, "a C compiler (cc) is needed: the Rust toolchain needs one too"
    src = repo_root / "tests" / "fmi-import"
    exe = tmp_path / "fmi3_step"
    subprocess.run([cc, "-std=gnu11", "-O1", f"-I{src / 'reference-fmus'}", str(src / "fmi3_step.c"),
                    str(src / "reference-fmus" / "FMI.c"), str(src / "reference-fmus" / "FMI3.c"),
                    "-ldl", "-lm", "-o", str(exe)], check=True)
    fmu = fmu_dir / "tvc_stand.fmu"
    md = read_model_description(str(fmu))
    unzipdir = Path(extract(str(fmu)))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = ["gimbal.pitch_true_deg", "ema1.stroke_true_mm", "ema1.motor_speed_true_rad_s", "ema1.motor_torque_n_m"]
    config = repo_root / "configs" / "callisto.toml"
    lib = unzipdir / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    run = subprocess.run([str(exe), str(lib), md.guid, str(vr["config_file"]), str(config), str(vr["pitch_cmd_deg"]),
                          "1.0", str(PERIOD_S), "0.1", "1.0", *[str(vr[n]) for n in names]],
                         capture_output=True, text=True, check=True)
    c_rows = np.array([[float(x) for x in line.split(",")] for line in run.stdout.splitlines()])
    assert c_rows.shape == (1000, 1 + len(names))
    result = simulate_fmu(str(fmu), stop_time=1.0, step_size=PERIOD_S, output_interval=PERIOD_S,
                          input=command_table([[0.0, 0.0, 0.0], [0.1, 1.0, 0.0]], 1.0),
                          start_values={"config_file": str(config)}, output=names)
    row = {round(t / PERIOD_S): i for i, t in enumerate(result["time"])}
    picks = [row[round(t / PERIOD_S)] for t in c_rows[:, 0]]
    for j, name in enumerate(names):
        a, b = c_rows[:, 1 + j], result[name][picks]
        assert np.max(np.abs(a)) > 0, name
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), name

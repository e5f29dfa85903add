"""Fixtures of the tvc-hil integration tests.

The vcan tests are meant to run under vcan-setup/with-vcan.sh (a VM with vcan0 on machines
whose kernel has no CAN): a missing interface FAILS them, it does not skip them.

Environment:
- TVC_HIL_BIN: path of the tvc-hil binary (required by every test that runs it).
- TVC_VCAN: the vcan interface (default vcan0; the kernel makes it CAN FD capable, MTU 72).
- TVC_VCAN_FD / TVC_VCAN_CLASSIC: the user-protocol tests' own interfaces, MTU 72 (default
  vcanfd0) and MTU 16 (default vcancl0); made with vcan-setup/vcan-up.sh --fd / --classic when
  the tests run as root (as in the VM).
Outputs go to pytest's tmp_path only.

Run (on these machines, from the repo root, after cargo build --release):
    TVC_HIL_BIN=$PWD/target/release/tvc-hil vcan-setup/with-vcan.sh --rwdir $PWD/target \
        --ro-cache $PWD/.venv --ro-cache $PWD/target/release -- .venv/bin/python -m pytest -v tests/
(or ./test.sh). On a bench PC with vcan0 up: TVC_HIL_BIN=... python -m pytest -v tests/
test_peer_e2e.py needs neither the binary nor vcan.
"""

from __future__ import annotations

import os
import subprocess
import tomllib
from pathlib import Path

import pytest

from tvc_peer.bench import run_stepped

REPO_ROOT = Path(__file__).resolve().parent.parent

# tests/host/ runs on the host (no vcan): `python -m pytest tests/host`, with its own pytest.ini.
collect_ignore = ["host"]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def tvc_hil_bin() -> Path:
    value = os.environ.get("TVC_HIL_BIN")
    if not value:
        pytest.fail("TVC_HIL_BIN is not set: point it at the simulator binary, e.g. "
                    "TVC_HIL_BIN=$PWD/target/release/tvc-hil (build it with cargo build --release)",
                    pytrace=False)
    path = Path(value)
    if not path.is_file() or not os.access(path, os.X_OK):
        pytest.fail(f"TVC_HIL_BIN={value} is not an executable file", pytrace=False)
    return path


@pytest.fixture(scope="session")
def vcan_iface() -> str:
    name = os.environ.get("TVC_VCAN", "vcan0")
    sys_dir = Path("/sys/class/net") / name
    if not sys_dir.exists():
        pytest.fail(f"CAN interface {name} does not exist ({sys_dir} missing). These tests need a vcan "
                    f"interface: run them under vcan-setup/with-vcan.sh (or create it: modprobe vcan; "
                    f"ip link add dev {name} type vcan; ip link set up {name})", pytrace=False)
    flags = int((sys_dir / "flags").read_text().strip(), 16)
    if not flags & 0x1:  # IFF_UP
        pytest.fail(f"CAN interface {name} exists but is down: ip link set up {name}", pytrace=False)
    return name


def _iface_state(name: str):
    """(exists, up, mtu) of a network interface, from sysfs."""
    sys_dir = Path("/sys/class/net") / name
    if not sys_dir.exists():
        return False, False, None
    flags = int((sys_dir / "flags").read_text().strip(), 16)
    return True, bool(flags & 0x1), int((sys_dir / "mtu").read_text().strip())


def _vcan_with_mtu(repo_root: Path, name: str, mtu: int, option: str) -> str:
    """`name` up with `mtu`; made so with vcan-setup/vcan-up.sh `option` when the tests run as
    root (as in the VM), else a clear failure."""
    exists, up, got = _iface_state(name)
    if not (exists and up and got == mtu) and os.geteuid() == 0:
        script = repo_root / "vcan-setup" / "vcan-up.sh"
        r = subprocess.run([str(script), option, name], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           timeout=60)
        if r.returncode != 0:
            pytest.fail(f"vcan-setup/vcan-up.sh {option} {name} failed (exit {r.returncode}): {r.stderr.strip()} "
                        f"(run the tests under vcan-setup/with-vcan.sh)", pytrace=False)
        exists, up, got = _iface_state(name)
    if not (exists and up and got == mtu):
        pytest.fail(f"vcan interface {name}: exists={exists} up={up} mtu={got}; this test needs it up with MTU "
                    f"{mtu}: sudo vcan-setup/vcan-up.sh {option} {name} (tests running as root make it "
                    f"themselves)", pytrace=False)
    return name


@pytest.fixture(scope="session")
def vcan_fd_iface(repo_root) -> str:
    """A CAN FD capable vcan of its own (MTU 72) for the user-protocol tests: TVC_VCAN_FD,
    default vcanfd0."""
    return _vcan_with_mtu(repo_root, os.environ.get("TVC_VCAN_FD", "vcanfd0"), 72, "--fd")


@pytest.fixture(scope="session")
def vcan_classic_iface(repo_root) -> str:
    """A classic-only vcan (MTU 16): TVC_VCAN_CLASSIC, default vcancl0. (A new vcan is FD
    capable, MTU 72, vcan0 included.)"""
    return _vcan_with_mtu(repo_root, os.environ.get("TVC_VCAN_CLASSIC", "vcancl0"), 16, "--classic")


@pytest.fixture(scope="session")
def dbc_path(repo_root) -> Path:
    path = repo_root / "can-protocol" / "dbc" / "tvc_bench.dbc"
    if not path.is_file():
        pytest.fail(f"shipped DBC missing: {path}", pytrace=False)
    return path


@pytest.fixture(scope="session")
def config_path(repo_root) -> Path:
    path = repo_root / "configs" / "callisto.toml"
    if not path.is_file():
        pytest.fail(f"default config missing: {path}", pytrace=False)
    return path


@pytest.fixture(scope="session")
def config(config_path) -> dict:
    with open(config_path, "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="session")
def period_s(config) -> float:
    return float(config["loop"]["period_s"])


@pytest.fixture
def bench(tvc_hil_bin, vcan_iface, dbc_path, config_path, period_s, tmp_path):
    """bench(cycles, profile, injections=None, name="run", **kw) -> BenchRun: one stepped session
    of the simulator (with the repo config) against the emulator, outputs in tmp_path/name."""
    def run(cycles, profile=None, injections=None, name="run", **kw):
        return run_stepped(tvc_hil_bin, vcan_iface, dbc_path, config_path, period_s,
                           tmp_path / name, cycles, profile, injections, **kw)
    return run

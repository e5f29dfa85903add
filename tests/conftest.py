"""Fixtures of the tvc-hil integration tests.

The vcan tests are meant to run under vcan-setup/with-vcan.sh (a VM with vcan0 on machines
whose kernel has no CAN): a missing interface FAILS them, it does not skip them.

Environment:
- TVC_HIL_BIN: path of the tvc-hil binary (required by every test that runs it).
- TVC_VCAN: the vcan interface (default vcan0).
Outputs go to pytest's tmp_path only.

Run (on these machines, from the repo root, after cargo build --release):
    TVC_HIL_BIN=$PWD/target/release/tvc-hil vcan-setup/with-vcan.sh --rwdir $PWD/target \
        --ro-cache $PWD/.venv --ro-cache $PWD/target/release -- .venv/bin/python -m pytest -v tests/
(or ./test.sh). On a bench PC with vcan0 up: TVC_HIL_BIN=... python -m pytest -v tests/
test_peer_e2e.py needs neither the binary nor vcan.
"""

from __future__ import annotations

import os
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

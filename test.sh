#!/usr/bin/env bash
# The test command of tvc-hil. On a Debian 12 machine, as root or with sudo:
#   ./test.sh              install what is missing, build, run the Rust tests, the host Python
#                          tests (the report in headless Chromium), then the Python vcan tests
#                          (directly where the kernel has vcan, else in a virtme-ng VM)
#   ./test.sh --host-only  only the Rust build and tests (no packages, no VM): quick local loop
# Extra arguments after -- go to pytest (e.g. ./test.sh -- -k step_response).
# Logs of the installs: target/test-logs/. Environment knobs: TVC_PYTHON (interpreter for
# .venv, default python3), TVC_VCAN_TIMEOUT (seconds for the vcan stage, default 1500).
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)
cd "$repo"

usage() {
    echo "usage: ./test.sh [-h] [--host-only] [-- PYTEST_ARGS...]"
}

host_only=0
pytest_extra=()
while [[ $# -gt 0 ]]; do
    case $1 in
        -h | --help) usage; exit 0 ;;
        --host-only) host_only=1; shift ;;
        --) shift; pytest_extra=("$@"); break ;;
        *) usage >&2; exit 2 ;;
    esac
done

t_start=$SECONDS
step() { echo "=== [$((SECONDS - t_start)) s] $*"; }
die() {
    echo "test.sh: error: $*" >&2
    exit 1
}

logs="$repo/target/test-logs"
mkdir -p "$logs"

# cargo from rustup may not be on PATH in a non-login shell.
if ! command -v cargo >/dev/null 2>&1 && [[ -x ${HOME:-/root}/.cargo/bin/cargo ]]; then
    PATH="${HOME:-/root}/.cargo/bin:$PATH"
fi
command -v cargo >/dev/null 2>&1 || die "cargo not found (install the Rust toolchain with rustup)"

SUDO=()
if [[ $EUID -ne 0 ]]; then
    SUDO=(sudo)
fi

# ------------------------------------------------------------------ Debian packages
pkg_installed() {
    [[ $(dpkg-query -W -f='${Status}' "$1" 2>/dev/null) == "install ok installed" ]]
}

# apt_ensure PKG...: install the packages that are missing (apt-get update only then).
apt_ensure() {
    local missing=() p
    for p in "$@"; do
        pkg_installed "$p" || missing+=("$p")
    done
    [[ ${#missing[@]} -gt 0 ]] || return 0
    step "installing Debian packages: ${missing[*]} (log: $logs/apt.log)"
    if [[ $EUID -ne 0 ]] && ! command -v sudo >/dev/null 2>&1; then
        die "packages ${missing[*]} are missing; run as root or install sudo"
    fi
    export DEBIAN_FRONTEND=noninteractive
    local apt_opts=(-y -q -o Dpkg::Use-Pty=0 -o Dpkg::Options::=--force-confold)
    {
        echo "### $(date -Is) apt-get update"
        "${SUDO[@]}" apt-get update -q
        echo "### $(date -Is) apt-get install ${missing[*]}"
        "${SUDO[@]}" apt-get install "${apt_opts[@]}" "${missing[@]}"
    } >>"$logs/apt.log" 2>&1 || {
        tail -n 30 "$logs/apt.log" >&2
        die "apt-get failed (see $logs/apt.log)"
    }
}

# ------------------------------------------------------------------ Python venv
ensure_venv() {
    local req="$repo/tests/requirements.txt" py stamp want have=""
    [[ -f $req ]] || die "missing $req"
    py=${TVC_PYTHON:-}
    if [[ -z $py ]]; then
        if command -v python3 >/dev/null 2>&1; then py=python3; else py=/usr/bin/python3; fi
    fi
    # The venv records its interpreter by absolute path; the VM guest sees the host's files,
    # so both a pyenv and Debian's /usr/bin/python3 work there.
    py=$(command -v "$py") || die "python interpreter '${TVC_PYTHON:-python3}' not found"
    want="$(sha256sum "$req" | cut -d' ' -f1) $("$py" -c 'import sys; print(sys.version.split()[0], sys.base_prefix)')"
    stamp="$repo/.venv/.requirements-stamp"
    [[ -f $stamp ]] && have=$(cat "$stamp")
    if [[ $have == "$want" ]] && "$repo/.venv/bin/python" -c 'import can, cantools, pytest, numpy, scipy' 2>/dev/null; then
        return 0
    fi
    step "creating .venv from tests/requirements.txt with $py (log: $logs/pip.log)"
    rm -rf "$repo/.venv"
    {
        "$py" -m venv "$repo/.venv" &&
            PIP_DISABLE_PIP_VERSION_CHECK=1 "$repo/.venv/bin/python" -m pip install -q -r "$req"
    } >>"$logs/pip.log" 2>&1 || {
        tail -n 30 "$logs/pip.log" >&2
        rm -rf "$repo/.venv"
        die "creating .venv failed (see $logs/pip.log)"
    }
    echo "$want" >"$stamp"
}

# ------------------------------------------------------------------ Rust
step "cargo build --release --workspace"
cargo build --release --workspace

step "cargo test --workspace"
cargo test --workspace

if [[ $host_only -eq 1 ]]; then
    step "done (--host-only: vcan tests skipped)"
    exit 0
fi

# ------------------------------------------------------------------ vcan tests
bin="$repo/target/release/tvc-hil"
[[ -x $bin ]] || die "$bin was not built"

apt_ensure iproute2 kmod can-utils python3-venv
mode=$(vcan-setup/can-support.sh)
if [[ $mode != native ]]; then
    # The VM: qemu, Debian's kernel (has CAN as modules), and the static busybox that
    # virtme-ng puts in its initramfs.
    apt_ensure qemu-system-x86 linux-image-amd64 busybox-static
fi
ensure_venv
mode=$(vcan-setup/can-support.sh)
if [[ $mode == none ]]; then
    vcan-setup/can-support.sh -v >/dev/null || true
    die "cannot run the vcan tests here (see above)"
fi

base_prefix=$("$repo/.venv/bin/python" -c 'import sys; print(sys.base_prefix)')
wv_args=(--rwdir "$repo/target" --timeout "${TVC_VCAN_TIMEOUT:-1500}")
# Read-only trees the tests read a lot: cached in the guest (speeds up imports ~5x).
for d in "$repo/.venv" "$base_prefix" "$repo/target/release"; do
    if [[ -d $d && $d != / && $d != /usr ]]; then wv_args+=(--ro-cache "$d"); fi
done

# Host tests: the run report rendered in headless Chromium (no vcan needed); rt-tests gives
# `tvc-hil latency` its cyclictest.
apt_ensure chromium rt-tests
step "host tests: pytest tests/host (report in headless Chromium)"
TVC_REQUIRE_CHROMIUM=1 TVC_HIL_BIN="$bin" "$repo/.venv/bin/python" -m pytest -p no:cacheprovider -v -rfEs \
    --junitxml="$repo/target/test-logs/pytest-host-junit.xml" tests/host ||
    die "host tests failed"

step "vcan tests ($mode): pytest tests/ with TVC_HIL_BIN=$bin"
rc=0
"${SUDO[@]}" env TVC_HIL_BIN="$bin" vcan-setup/with-vcan.sh "${wv_args[@]}" -- \
    "$repo/.venv/bin/python" -m pytest -p no:cacheprovider -v -rfEs \
    --junitxml="$repo/target/test-logs/pytest-junit.xml" \
    tests/ "${pytest_extra[@]}" || rc=$?
case $rc in
    0) step "all tests passed" ;;
    5) die "pytest collected no tests (exit 5): that counts as a failure" ;;
    124) die "the vcan stage timed out" ;;
    *) die "vcan tests failed (exit $rc)" ;;
esac

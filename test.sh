#!/usr/bin/env bash
# The test command of tvc-hil. On a Debian 12 machine, as root or with sudo:
#   ./test.sh              install what is missing, build, run the Rust tests, the host Python
#                          tests (the report in headless Chromium, the FMUs in FMPy), then the Python vcan tests
#                          (directly where the kernel has vcan, else in a virtme-ng VM)
#   ./test.sh --host-only  only the Rust build and tests (no packages, no VM): quick local loop
# Extra arguments after -- go to pytest (e.g. ./test.sh -- -k step_response).
# Ends with a one-line summary (counts and time of each stage), also after a failure.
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

# ------------------------------------------------------------------ summary
# Per stage: its state (not run / running / ok / FAILED), its duration, its counts. The
# one-line summary is printed at exit whatever happened (EXIT trap), so also after a die.
declare -A st_state=([build]="not run" [rust]="not run" [host]="not run" [vcan]="not run")
declare -A st_t0=() st_secs=() st_counts=()
stage_begin() {
    st_state[$1]=running
    st_t0[$1]=$SECONDS
}
stage_end() { # NAME ok|FAILED
    st_state[$1]=$2
    st_secs[$1]=$((SECONDS - st_t0[$1]))
}
# cargo_counts LOG: "P passed, F failed, I ignored" summed over cargo's `test result:` lines.
cargo_counts() {
    grep -E '^test result: ' "$1" 2>/dev/null | awk '
        { for (i = 1; i <= NF; i++) { v = $(i - 1) + 0
            if ($i ~ /^passed/) p += v; else if ($i ~ /^failed/) f += v; else if ($i ~ /^ignored/) g += v } n++ }
        END { if (n) printf "%d passed, %d failed, %d ignored", p, f, g }'
}
# junit_counts XML: "P passed, F failed, S skipped" from pytest's first <testsuite> element.
junit_counts() {
    [[ -s $1 ]] || return 0
    local tag n f e k
    tag=$(grep -o -m1 '<testsuite [^>]*>' "$1") || return 0
    attr() { sed -n "s/.* $1=\"\([0-9]*\)\".*/\1/p" <<<"$tag"; }
    n=$(attr tests) f=$(attr failures) e=$(attr errors) k=$(attr skipped)
    printf '%d passed, %d failed, %d skipped' $((${n:-0} - ${f:-0} - ${e:-0} - ${k:-0})) $((${f:-0} + ${e:-0})) "${k:-0}"
}
summary() {
    local rc=$? name label line="" part
    [[ ${st_state[rust]} == "not run" ]] || st_counts[rust]=$(cargo_counts "$logs/cargo-test.log")
    [[ ${st_state[host]} == "not run" ]] || st_counts[host]=$(junit_counts "$logs/pytest-host-junit.xml")
    [[ ${st_state[vcan]} == "not run" ]] || st_counts[vcan]=$(junit_counts "$logs/pytest-junit.xml")
    for name in build rust host vcan; do
        case $name in build) label=build ;; rust) label="Rust tests" ;; host) label="host tests" ;; vcan) label="vcan tests" ;; esac
        if [[ ${st_state[$name]} == running ]]; then # died inside the stage
            st_state[$name]=FAILED
            st_secs[$name]=$((SECONDS - st_t0[$name]))
        fi
        part="$label ${st_state[$name]}"
        if [[ ${st_state[$name]} != "not run" ]]; then
            [[ $name == build ]] || part+=": ${st_counts[$name]:-no results}"
            part+=" (${st_secs[$name]} s)"
        fi
        line+="${line:+; }$part"
    done
    echo "test.sh: summary: $line; total $((SECONDS - t_start)) s, exit $rc"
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
    if [[ $have == "$want" ]] && "$repo/.venv/bin/python" -c 'import can, cantools, pytest, numpy, scipy, fmpy, distributed' 2>/dev/null; then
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
trap summary EXIT

step "cargo build --release --workspace"
stage_begin build
cargo build --release --workspace
# The FMUs (docs/fmu.md) from the library just built: target/fmu/tvc_{stand,vehicle}.fmu.
target/release/tvc-fmu fmu --out "$repo/target/fmu"
stage_end build ok

step "cargo test --workspace (log: $logs/cargo-test.log)"
stage_begin rust
cargo test --workspace 2>&1 | tee "$logs/cargo-test.log" || die "Rust tests failed"
stage_end rust ok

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
step "host tests: pytest tests/host (report in headless Chromium, the FMUs in FMPy)"
rm -f "$logs/pytest-host-junit.xml" "$logs/pytest-junit.xml"
stage_begin host
TVC_REQUIRE_CHROMIUM=1 TVC_HIL_BIN="$bin" TVC_FMU_DIR="$repo/target/fmu" "$repo/.venv/bin/python" -m pytest -p no:cacheprovider -v -rfEs \
    --junitxml="$repo/target/test-logs/pytest-host-junit.xml" tests/host ||
    die "host tests failed"
stage_end host ok

step "vcan tests ($mode): pytest tests/ with TVC_HIL_BIN=$bin"
stage_begin vcan
rc=0
"${SUDO[@]}" env TVC_HIL_BIN="$bin" vcan-setup/with-vcan.sh "${wv_args[@]}" -- \
    "$repo/.venv/bin/python" -m pytest -p no:cacheprovider -v -rfEs \
    --junitxml="$repo/target/test-logs/pytest-junit.xml" \
    tests/ "${pytest_extra[@]}" || rc=$?
case $rc in
    0) stage_end vcan ok; step "all tests passed" ;;
    5) die "pytest collected no tests (exit 5): that counts as a failure" ;;
    124) die "the vcan stage timed out (see the [with-vcan] messages above)" ;;
    125) die "the vcan stage could not run its tests: VM or setup failure (exit 125; see the [with-vcan] messages above)" ;;
    *) die "vcan tests failed (exit $rc)" ;;
esac

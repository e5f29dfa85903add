#!/usr/bin/env bash
# Create and bring up a virtual CAN (vcan) interface. Idempotent.
set -euo pipefail

usage() {
    echo "usage: $(basename "$0") [-h] IFACE   (e.g. vcan0; needs root and a kernel with CONFIG_CAN_VCAN)"
}

if [[ $# -ge 1 && ( $1 == -h || $1 == --help ) ]]; then
    usage
    exit 0
fi
if [[ $# -ne 1 || -z $1 ]]; then
    usage >&2
    exit 2
fi
iface=$1

die() {
    echo "vcan-up.sh: error: $*" >&2
    exit 1
}

command -v ip >/dev/null 2>&1 || die "'ip' not found (install iproute2)"

# Already there? Then only make sure it is a vcan and up.
if ip link show dev "$iface" >/dev/null 2>&1; then
    if ! grep -qw vcan <<<"$(ip -details link show dev "$iface")"; then
        die "interface $iface exists but is not a vcan interface"
    fi
    if ! grep -q '[<,]UP[,>]' <<<"$(ip link show dev "$iface")"; then
        [[ $EUID -eq 0 ]] || die "$iface is down and bringing it up needs root (run with sudo)"
        ip link set up dev "$iface"
    fi
    echo "vcan-up.sh: $iface is up"
    exit 0
fi

[[ $EUID -eq 0 ]] || die "creating $iface needs root (run with sudo)"

if [[ ! -d /sys/module/vcan ]]; then
    if ! modprobe vcan 2>/dev/null; then
        cfg=""
        if [[ -r /proc/config.gz ]]; then
            cfg=$(zcat /proc/config.gz 2>/dev/null | grep -E '^(# )?CONFIG_CAN(_VCAN)?[= ]' | tr '\n' ' ' || true)
        fi
        die "cannot load the vcan module: this kernel ($(uname -r)) lacks CAN/vcan support${cfg:+ ($cfg)}." \
            "Use vcan-setup/with-vcan.sh, which falls back to a virtme-ng VM with a CAN-capable kernel."
    fi
fi

if ! err=$(ip link add dev "$iface" type vcan 2>&1); then
    # Lost a race with someone else creating it?
    if ! ip link show dev "$iface" >/dev/null 2>&1; then
        die "ip link add dev $iface type vcan failed: $err (kernel $(uname -r) lacks vcan support?)"
    fi
fi
ip link set up dev "$iface"
echo "vcan-up.sh: $iface is up"

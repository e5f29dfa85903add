#!/usr/bin/env bash
# Create and bring up a virtual CAN (vcan) interface. Idempotent.
# The kernel makes a new vcan CAN FD capable (MTU 72, struct canfd_frame). --fd makes sure of
# that (MTU 72), --classic sets MTU 16 (struct can_frame: classic frames only); without either
# option an existing interface's MTU is left as it is.
set -euo pipefail

usage() {
    echo "usage: $(basename "$0") [-h] [--fd | --classic] IFACE   (e.g. vcan0; needs root and a kernel with CONFIG_CAN_VCAN)"
    echo "  --fd       MTU 72: CAN FD frames too (a new vcan has it already)"
    echo "  --classic  MTU 16: classic CAN frames only"
    echo "  (an existing vcan with another MTU is taken down, changed and brought up)"
}

mtu_want=""
while [[ $# -ge 1 ]]; do
    case $1 in
        -h | --help) usage; exit 0 ;;
        --fd) mtu_want=72; shift ;;
        --classic) mtu_want=16; shift ;;
        -*) usage >&2; exit 2 ;;
        *) break ;;
    esac
done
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

mtu_of() { cat "/sys/class/net/$iface/mtu" 2>/dev/null || echo "?"; }

up_note() {
    local mtu
    mtu=$(mtu_of)
    case $mtu in
        72) echo " (MTU 72: CAN FD)" ;;
        16) echo " (MTU 16: classic CAN)" ;;
        *) echo " (MTU $mtu)" ;;
    esac
}

# set_mtu: the requested MTU, if any and different (vcan changes it only while down).
set_mtu() {
    [[ -n $mtu_want && $(mtu_of) != "$mtu_want" ]] || return 0
    [[ $EUID -eq 0 ]] || die "$iface has MTU $(mtu_of), $mtu_want wanted; changing it needs root (run with sudo)"
    ip link set down dev "$iface"
    ip link set dev "$iface" mtu "$mtu_want" || die "ip link set dev $iface mtu $mtu_want failed"
}

# Already there? Then only make sure it is a vcan (with the MTU asked for) and up.
if ip link show dev "$iface" >/dev/null 2>&1; then
    if ! grep -qw vcan <<<"$(ip -details link show dev "$iface")"; then
        die "interface $iface exists but is not a vcan interface"
    fi
    set_mtu
    if ! grep -q '[<,]UP[,>]' <<<"$(ip link show dev "$iface")"; then
        [[ $EUID -eq 0 ]] || die "$iface is down and bringing it up needs root (run with sudo)"
        ip link set up dev "$iface"
    fi
    echo "vcan-up.sh: $iface is up$(up_note)"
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
set_mtu
ip link set up dev "$iface"
echo "vcan-up.sh: $iface is up$(up_note)"

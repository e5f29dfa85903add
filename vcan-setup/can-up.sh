#!/usr/bin/env bash
# Configure and bring up a real SocketCAN interface (bench PC with a CAN adapter).
set -euo pipefail

usage() {
    echo "usage: $(basename "$0") [-h] IFACE BITRATE [--fd DBITRATE] [--restart-ms MS]"
    echo "  e.g. $(basename "$0") can0 1000000             classic CAN at 1 Mbit/s"
    echo "       $(basename "$0") can0 1000000 --fd 5000000 CAN FD, 5 Mbit/s data phase"
}

die() {
    echo "can-up.sh: error: $*" >&2
    exit 1
}

if [[ $# -ge 1 && ( $1 == -h || $1 == --help ) ]]; then
    usage
    exit 0
fi
if [[ $# -lt 2 ]]; then
    usage >&2
    exit 2
fi
iface=$1
bitrate=$2
shift 2
dbitrate=""
restart_ms=100
while [[ $# -gt 0 ]]; do
    case $1 in
        --fd)
            [[ $# -ge 2 ]] || { usage >&2; exit 2; }
            dbitrate=$2
            shift 2
            ;;
        --restart-ms)
            [[ $# -ge 2 ]] || { usage >&2; exit 2; }
            restart_ms=$2
            shift 2
            ;;
        -h | --help)
            usage
            exit 0
            ;;
        *)
            usage >&2
            exit 2
            ;;
    esac
done

[[ $bitrate =~ ^[0-9]+$ ]] || die "BITRATE must be a number in bit/s, got '$bitrate'"
[[ -z $dbitrate || $dbitrate =~ ^[0-9]+$ ]] || die "DBITRATE must be a number in bit/s, got '$dbitrate'"
[[ $restart_ms =~ ^[0-9]+$ ]] || die "--restart-ms must be a number, got '$restart_ms'"
command -v ip >/dev/null 2>&1 || die "'ip' not found (install iproute2)"
[[ $EUID -eq 0 ]] || die "configuring $iface needs root (run with sudo)"

if [[ ! -d /proc/sys/net/can && ! -d /sys/module/can ]]; then
    modprobe can 2>/dev/null || true
    modprobe can_raw 2>/dev/null || true
fi
if ! ip link show dev "$iface" >/dev/null 2>&1; then
    cfg=""
    [[ -r /proc/config.gz ]] && cfg=$(zcat /proc/config.gz 2>/dev/null || true)
    if grep -q '^# CONFIG_CAN is not set' <<<"$cfg"; then
        die "this kernel ($(uname -r)) has no CAN support at all (CONFIG_CAN is not set)"
    fi
    die "no interface $iface (is the adapter plugged in and its driver loaded? see 'ip -br link')"
fi
if ! grep -qE '^\s+can ' <<<"$(ip -details link show dev "$iface")"; then
    die "$iface is not a CAN controller interface (a vcan needs no bitrate: use vcan-up.sh)"
fi

ip link set dev "$iface" down
if [[ -n $dbitrate ]]; then
    ip link set dev "$iface" type can bitrate "$bitrate" dbitrate "$dbitrate" fd on restart-ms "$restart_ms"
else
    ip link set dev "$iface" type can bitrate "$bitrate" fd off restart-ms "$restart_ms" 2>/dev/null ||
        ip link set dev "$iface" type can bitrate "$bitrate" restart-ms "$restart_ms"
fi
ip link set dev "$iface" up
echo "can-up.sh: $iface up at $bitrate bit/s${dbitrate:+, FD data phase $dbitrate bit/s}"
ip -details -brief link show dev "$iface" 2>/dev/null || true

#!/usr/bin/env bash
# Detect how SocketCAN/vcan tests can run on this machine. Prints one word:
#   native  this kernel can create vcan interfaces (run tests directly)
#   vm      it cannot, but a virtme-ng VM with a CAN-capable kernel can be booted
#   none    neither
# With --kernel, prints instead the /boot/vmlinuz-* the VM would boot (exit 1 if none).
# With --vng, prints the vng executable that would be used (exit 1 if none).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/.." && pwd)

usage() {
    echo "usage: $(basename "$0") [-h] [-v] [--kernel | --vng]"
    echo "  prints native | vm | none; -v explains the decision on stderr"
}

verbose=0
what=mode
while [[ $# -gt 0 ]]; do
    case $1 in
        -h | --help) usage; exit 0 ;;
        -v | --verbose) verbose=1 ;;
        --kernel) what=kernel ;;
        --vng) what=vng ;;
        *) usage >&2; exit 2 ;;
    esac
    shift
done

say() {
    if [[ $verbose -eq 1 ]]; then echo "can-support: $*" >&2; fi
    return 0
}

# Value of CONFIG_$1 for the running kernel ("y", "m" or ""), "?" if no config is readable.
kconfig() {
    local name=$1 cfg=""
    if [[ -r /proc/config.gz ]]; then
        cfg=$(zcat /proc/config.gz 2>/dev/null || true)
    elif [[ -r /boot/config-$(uname -r) ]]; then
        cfg=$(cat "/boot/config-$(uname -r)")
    else
        echo "?"
        return 0
    fi
    sed -n "s/^CONFIG_${name}=\\(.*\\)\$/\\1/p" <<<"$cfg" | head -n1
}

native_ok() {
    if [[ $EUID -eq 0 ]] && command -v ip >/dev/null 2>&1; then
        # Definitive: really create (and delete) a throwaway vcan interface.
        modprobe vcan >/dev/null 2>&1 || true
        local probe="tvcprobe$$"
        probe=${probe:0:15}
        if ip link add dev "$probe" type vcan >/dev/null 2>&1; then
            ip link del dev "$probe" >/dev/null 2>&1 || true
            say "created and deleted a test vcan interface ($probe): native"
            return 0
        fi
        say "'ip link add ... type vcan' fails on kernel $(uname -r)"
        return 1
    fi
    # Not root: judge from the kernel configuration and the module files.
    if [[ -d /sys/module/vcan ]]; then
        say "vcan module is loaded"
        return 0
    fi
    local v
    v=$(kconfig CAN_VCAN)
    case $v in
        y) say "CONFIG_CAN_VCAN=y"; return 0 ;;
        m)
            if modinfo vcan >/dev/null 2>&1; then
                say "CONFIG_CAN_VCAN=m and the module is installed"
                return 0
            fi
            say "CONFIG_CAN_VCAN=m but no vcan module is installed for $(uname -r)"
            return 1
            ;;
        "?") say "no kernel config readable and not root: cannot tell, assuming not native"; return 1 ;;
        *) say "CONFIG_CAN_VCAN is not set in kernel $(uname -r)"; return 1 ;;
    esac
}

# Newest /boot/vmlinuz-<ver> whose modules include vcan (or that has it built in).
find_kernel() {
    local k ver best="" bestver=""
    for k in /boot/vmlinuz-*; do
        [[ -f $k && -r $k ]] || continue
        ver=${k#/boot/vmlinuz-}
        if compgen -G "/lib/modules/$ver/kernel/drivers/net/can/vcan.ko*" >/dev/null ||
            grep -qs '^CONFIG_CAN_VCAN=y' "/boot/config-$ver"; then
            if [[ -z $bestver ]] || [[ $(printf '%s\n%s\n' "$bestver" "$ver" | sort -V | tail -n1) == "$ver" ]]; then
                best=$k
                bestver=$ver
            fi
        else
            say "$k: no vcan module in /lib/modules/$ver"
        fi
    done
    [[ -n $best ]] || return 1
    echo "$best"
}

find_vng() {
    if [[ -n ${VNG:-} && -x ${VNG:-} ]]; then
        echo "$VNG"
    elif [[ -x $repo/.venv/bin/vng ]]; then
        echo "$repo/.venv/bin/vng"
    elif command -v vng >/dev/null 2>&1; then
        command -v vng
    else
        return 1
    fi
}

static_busybox_ok() {
    local b
    for b in busybox-static busybox.static busybox; do
        for p in $(type -ap "$b" 2>/dev/null) /usr/local/bin/$b /usr/bin/$b /bin/$b /usr/sbin/$b /sbin/$b; do
            [[ -f $p ]] || continue
            if ! ldd "$p" >/dev/null 2>&1; then
                return 0 # "not a dynamic executable"
            fi
        done
    done
    return 1
}

vm_ok() {
    local ok=0 k v
    if ! command -v "qemu-system-$(uname -m)" >/dev/null 2>&1; then
        say "no qemu-system-$(uname -m) (apt-get install qemu-system-x86)"
        ok=1
    fi
    if k=$(find_kernel); then
        say "VM kernel: $k"
    else
        say "no readable /boot/vmlinuz-* with CAN modules (apt-get install linux-image-amd64; run as root: /boot/vmlinuz-* is root-only on Debian)"
        ok=1
    fi
    if v=$(find_vng); then
        say "vng: $v"
    else
        say "no vng (pip install virtme-ng, e.g. into $repo/.venv)"
        ok=1
    fi
    if ! static_busybox_ok; then
        say "no statically linked busybox, which virtme-ng needs (apt-get install busybox-static)"
        ok=1
    fi
    return $ok
}

case $what in
    kernel) find_kernel; exit ;;
    vng) find_vng; exit ;;
esac

if native_ok; then
    echo native
elif vm_ok; then
    echo vm
else
    echo none
fi

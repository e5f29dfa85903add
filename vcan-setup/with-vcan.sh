#!/usr/bin/env bash
# Run a command with vcan interface(s) up.
#  - native: this kernel has vcan -> vcan-up.sh, then the command runs directly.
#  - vm: it has not -> the command runs as root inside a virtme-ng VM (Debian's kernel, TCG
#    emulation) that sees the host's files read-only, except the --rwdir directories.
# The exit status is the command's (125: setup failed, 124: --timeout expired).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

usage() {
    cat <<EOF
usage: $(basename "$0") [-h] [--iface NAME]... [--rwdir DIR]... [--ro-cache DIR]... [--env NAME]...
                   [--mode auto|native|vm]
                   [--kernel VMLINUZ] [--memory SIZE] [--cpus N] [--timeout SECONDS] [--keep-tmp] [--tmp-on-rwdir]
                   -- CMD [ARGS...]
  --iface NAME   vcan interface to create (repeatable; default vcan0)
  --rwdir DIR    directory writable inside the VM (repeatable; created if missing). Everything
                 else is read-only there (the guest's /tmp is writable but lives in guest RAM).
  TMPDIR         in the VM: a tmpfs in guest RAM (full POSIX semantics). When the command
                 fails (or with --keep-tmp) its content is copied back to the host, to
                 FIRST_RWDIR/vcan-tmp/run-*/tmp (the 5 newest run dirs are kept).
  --tmp-on-rwdir TMPDIR directly in FIRST_RWDIR/vcan-tmp/run-*/tmp instead (9p: written
                 through to the host, slower, and ftruncate() etc. of an open but unlinked
                 file fail with ENOENT there, e.g. pytest's default fd capture crashes).
  --ro-cache DIR Speed-up (VM only): the guest mounts DIR read-only with 9p cache=loose, i.e.
                 cached in guest memory (repeatable). For trees that do not change during the
                 run and are read a lot: a venv, the Python installation, target/release.
                 Importing numpy+scipy+cantools+can+pytest drops ~5x with it.
  --env NAME     also pass variable NAME into the VM (repeatable). Always passed: TVC_*,
                 PYTHON*, PYTEST_*, RUST_*, CARGO_*, CI, PATH, HOME, USER, LOGNAME, LANG, LC_*,
                 TZ, TERM, NO_COLOR, FORCE_COLOR; PYTHONDONTWRITEBYTECODE=1 and TMPDIR are set.
  --mode         force native or vm (default auto: vcan-setup/can-support.sh decides)
  --kernel       kernel for the VM (default: newest /boot/vmlinuz-* with vcan modules)
  --memory SIZE  VM memory (default 2G); --cpus N (default: all host CPUs)
  --timeout S    kill the VM/command after S seconds (default 1800; 0 = none)
EOF
}

die() {
    echo "with-vcan.sh: error: $*" >&2
    exit 125
}
log() { echo "[with-vcan] $*" >&2; }

ifaces=()
rwdirs=()
rocache=()
extra_env=()
mode=auto
kernel=${TVC_VCAN_KERNEL:-}
memory=2G
cpus=""
timeout_s=1800
keep_tmp=0
tmp_on_rwdir=0
while [[ $# -gt 0 ]]; do
    case $1 in
        -h | --help) usage; exit 0 ;;
        --iface) [[ $# -ge 2 ]] || die "--iface needs a value"; ifaces+=("$2"); shift 2 ;;
        --iface=*) ifaces+=("${1#*=}"); shift ;;
        --rwdir) [[ $# -ge 2 ]] || die "--rwdir needs a value"; rwdirs+=("$2"); shift 2 ;;
        --rwdir=*) rwdirs+=("${1#*=}"); shift ;;
        --ro-cache) [[ $# -ge 2 ]] || die "--ro-cache needs a value"; rocache+=("$2"); shift 2 ;;
        --ro-cache=*) rocache+=("${1#*=}"); shift ;;
        --env) [[ $# -ge 2 ]] || die "--env needs a value"; extra_env+=("$2"); shift 2 ;;
        --env=*) extra_env+=("${1#*=}"); shift ;;
        --mode) [[ $# -ge 2 ]] || die "--mode needs a value"; mode=$2; shift 2 ;;
        --mode=*) mode=${1#*=}; shift ;;
        --kernel) [[ $# -ge 2 ]] || die "--kernel needs a value"; kernel=$2; shift 2 ;;
        --kernel=*) kernel=${1#*=}; shift ;;
        --memory | -m) [[ $# -ge 2 ]] || die "--memory needs a value"; memory=$2; shift 2 ;;
        --memory=*) memory=${1#*=}; shift ;;
        --cpus) [[ $# -ge 2 ]] || die "--cpus needs a value"; cpus=$2; shift 2 ;;
        --cpus=*) cpus=${1#*=}; shift ;;
        --timeout) [[ $# -ge 2 ]] || die "--timeout needs a value"; timeout_s=$2; shift 2 ;;
        --timeout=*) timeout_s=${1#*=}; shift ;;
        --keep-tmp) keep_tmp=1; shift ;;
        --tmp-on-rwdir) tmp_on_rwdir=1; shift ;;
        --) shift; break ;;
        *) usage >&2; exit 2 ;;
    esac
done
[[ $# -ge 1 ]] || { usage >&2; exit 2; }
[[ ${#ifaces[@]} -gt 0 ]] || ifaces=(vcan0)
for i in "${ifaces[@]}"; do
    [[ $i =~ ^[A-Za-z0-9_.-]{1,15}$ ]] || die "bad interface name '$i'"
done
[[ $timeout_s =~ ^[0-9]+$ ]] || die "--timeout must be a whole number of seconds"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

if [[ $mode == auto ]]; then
    mode=$("$here/can-support.sh")
fi
case $mode in
    native | vm) ;;
    none)
        "$here/can-support.sh" -v >/dev/null || true
        die "this machine can neither create vcan interfaces nor boot a VM for them (see above)"
        ;;
    *) die "bad --mode '$mode' (auto, native or vm)" ;;
esac

# Always through timeout(1) (a duration of 0 disables it), so the command gets a process
# group of its own that can be signalled as a whole.
with_timeout() {
    timeout --kill-after=30 "$timeout_s" "$@"
}

# ---------------------------------------------------------------- native
if [[ $mode == native ]]; then
    for i in "${ifaces[@]}"; do
        "$here/vcan-up.sh" "$i" >&2 || die "could not bring up $i"
    done
    t0=$(now)
    rc=0
    with_timeout "$@" || rc=$?
    log "native: command exited $rc after $(elapsed "$t0" "$(now)") s"
    exit "$rc"
fi

# ---------------------------------------------------------------- vm
[[ $EUID -eq 0 ]] || log "warning: not root; the VM kernel in /boot is usually readable by root only"
if [[ -z $kernel ]]; then
    kernel=$("$here/can-support.sh" --kernel) || die "no /boot/vmlinuz-* with CAN modules (apt-get install linux-image-amd64)"
fi
[[ -r $kernel ]] || die "kernel $kernel is not readable"
vng=$("$here/can-support.sh" --vng) || die "vng not found (pip install virtme-ng, e.g. into the repo's .venv)"

# Absolute, existing rwdirs (9p-shared into the guest at the same path).
abs_rwdirs=()
for d in "${rwdirs[@]}"; do
    mkdir -p -- "$d"
    abs_rwdirs+=("$(cd -- "$d" && pwd -P)")
done

abs_rocache=()
for d in "${rocache[@]}"; do
    [[ -d $d ]] || die "--ro-cache $d: no such directory"
    a=$(cd -- "$d" && pwd -P)
    [[ $a =~ ^/[A-Za-z0-9_./+@-]+$ ]] || die "--ro-cache $a: only plain path characters are supported"
    for r in "${abs_rwdirs[@]}"; do
        [[ $r/ == "$a"/* ]] && die "--ro-cache $a contains the --rwdir $r (it would hide it)"
    done
    abs_rocache+=("$a")
done

cwd=$(pwd -P)
run_id="run-$(date +%Y%m%d-%H%M%S)-$$"
# guest_tmp: TMPDIR in the guest when on the rwdir ("" = tmpfs in guest RAM);
# keep_dir: where a RAM TMPDIR is copied back to on failure ("" = nowhere).
guest_tmp=""
keep_dir=""
if [[ ${#abs_rwdirs[@]} -gt 0 ]]; then
    run_dir="${abs_rwdirs[0]}/vcan-tmp/$run_id"
    mkdir -p "$run_dir/tmp"
    if [[ $tmp_on_rwdir -eq 1 ]]; then guest_tmp="$run_dir/tmp"; else keep_dir="$run_dir/tmp"; fi
else
    # Host /tmp is the lower layer of an overlay on the guest's /tmp: our script is visible
    # there. (Not $TMPDIR: /var/tmp and /run are tmpfs in the guest, hiding the host's.)
    run_dir=$(mktemp -d /tmp/with-vcan.XXXXXX)
    [[ $tmp_on_rwdir -eq 0 ]] || log "warning: --tmp-on-rwdir without --rwdir: TMPDIR stays in guest RAM"
fi
if [[ ${#abs_rwdirs[@]} -gt 0 ]]; then
    # Runs that failed keep their directory for inspection: keep the 5 newest, and any younger
    # than an hour (could belong to a run still going on).
    find "${abs_rwdirs[0]}/vcan-tmp" -mindepth 1 -maxdepth 1 -name 'run-*' -mmin +60 -printf '%T@ %p\n' |
        sort -rn | tail -n +6 | cut -d' ' -f2- | while IFS= read -r old; do rm -rf -- "$old"; done
fi
# shellcheck disable=SC2317 # invoked by the EXIT trap
cleanup() {
    local rc=$?
    if [[ $rc -eq 0 && $keep_tmp -eq 0 ]]; then
        rm -rf -- "$run_dir"
    else
        log "kept $run_dir"
    fi
}
trap cleanup EXIT

# PATH inside the guest: the caller's, plus the sbin directories for ip/modprobe.
guest_path=${PATH:-/usr/bin:/bin}
for p in /usr/local/sbin /usr/sbin /sbin; do
    case ":$guest_path:" in *":$p:"*) ;; *) guest_path="$guest_path:$p" ;; esac
done

script="$run_dir/guest.sh"
{
    echo '#!/bin/bash'
    echo '# generated by vcan-setup/with-vcan.sh; runs inside the virtme-ng guest'
    # Environment: an explicit list, since vng passes none of the caller's variables.
    while IFS= read -r name; do
        case $name in
            TVC_* | PYTHON* | PYTEST_* | RUST_* | CARGO_* | CI | HOME | USER | LOGNAME | LANG | LC_* | TZ | TERM | NO_COLOR | FORCE_COLOR) ;;
            *)
                keep=0
                for e in "${extra_env[@]}"; do [[ $e == "$name" ]] && keep=1; done
                [[ $keep -eq 1 ]] || continue
                ;;
        esac
        printf 'export %s=%q\n' "$name" "${!name}"
    done < <(compgen -e | sort)
    printf 'export PATH=%q\n' "$guest_path"
    printf 'guest_tmp=%q\n' "$guest_tmp"
    printf 'keep_dir=%q\n' "$keep_dir"
    printf 'keep_always=%q\n' "$keep_tmp"
    echo 'export PYTHONDONTWRITEBYTECODE=1'
    printf 'export TVC_VCAN_MODE=vm TVC_VCAN_IFACES=%q\n' "${ifaces[*]}"
    printf 'vcan_up=%q\n' "$here/vcan-up.sh"
    printf 'ifaces=('; printf ' %q' "${ifaces[@]}"; printf ' )\n'
    printf 'cwd=%q\n' "$cwd"
    printf 'rocache=('
    if [[ ${#abs_rocache[@]} -gt 0 ]]; then printf ' %q' "${abs_rocache[@]}"; fi
    printf ' )\n'
    printf 'cmd=('; printf ' %q' "$@"; printf ' )\n'
    cat <<'GUEST'
set -u
up=$(cut -d" " -f1 /proc/uptime)
echo "[with-vcan] guest $(uname -r) up, kernel uptime ${up} s" >&2
for m in can can_raw vcan; do
    modprobe "$m" || { echo "[with-vcan] modprobe $m failed" >&2; exit 125; }
done
for i in "${ifaces[@]}"; do
    "$vcan_up" "$i" >&2 || exit 125
done
# virtme-ng mounts --rodir dirs with 9p cache=none (every stat/read goes to the host, slowly
# under TCG); remount the --ro-cache ones with cache=loose.
for d in "${rocache[@]}"; do
    tag=$(awk -v d="$d" '$2 == d && $3 == "9p" { t = $1 } END { print t }' /proc/mounts)
    if [[ -n $tag ]] && umount "$d" 2>/dev/null; then
        mount -t 9p -o ro,trans=virtio,version=9p2000.L,access=any,msize=524288,cache=loose "$tag" "$d" ||
            { echo "[with-vcan] remounting $d failed" >&2; exit 125; }
    else
        echo "[with-vcan] warning: could not remount $d cached" >&2
    fi
done
if [[ -z $guest_tmp ]]; then
    guest_tmp=/run/with-vcan-tmp
    mkdir -p "$guest_tmp" && mount -t tmpfs -o mode=1777,size=75% tmpfs "$guest_tmp" ||
        { echo "[with-vcan] cannot mount a tmpfs on $guest_tmp" >&2; exit 125; }
fi
export TMPDIR=$guest_tmp
cd "$cwd" || exit 125
t0=$(date +%s.%N)
"${cmd[@]}"
rc=$?
t1=$(date +%s.%N)
if [[ -n $keep_dir && ( $rc -ne 0 || $keep_always -eq 1 ) ]]; then
    cp -a "$guest_tmp/." "$keep_dir/" 2>/dev/null ||
        echo "[with-vcan] warning: copying TMPDIR back was incomplete" >&2
    echo "[with-vcan] guest TMPDIR ($guest_tmp) copied to $keep_dir" >&2
fi
echo "[with-vcan] command exited $rc after $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }') s (guest clock)" >&2
exit "$rc"
GUEST
} >"$script"
chmod +x "$script"

# --force-9p: Debian 12's virtiofsd (qemu's old C one) is not usable by virtme-ng, which
# would otherwise wait ~3 s for it before falling back to 9p.
vng_args=(--disable-kvm --force-9p -r "$kernel" -m "$memory" --cwd "$cwd")
if [[ -n $cpus ]]; then vng_args+=(--cpus "$cpus"); fi
for d in "${abs_rwdirs[@]}"; do vng_args+=(--rwdir "$d"); done
for d in "${abs_rocache[@]}"; do vng_args+=(--rodir "$d"); done
vng_args+=(--exec "bash $(printf '%q' "$script")")

log "vm: booting $kernel under TCG (${memory} RAM), rw: ${abs_rwdirs[*]:-none}, cached ro: ${abs_rocache[*]:-none}, TMPDIR=${guest_tmp:-tmpfs in guest RAM}"
# QEMU re-opens /proc/self/fd/{1,2} itself: on a regular file it would start writing at
# offset 0 over what is already there. Hand it pipes, so any stdout/stderr works (CI logs).
exec 5> >(cat)
outpid=$!
exec 6> >(cat >&2)
errpid=$!
vng_stdin=/dev/stdin
[[ -t 0 ]] || vng_stdin=/dev/null # CI: no usable stdin; give QEMU an empty one
t0=$(now)
# (timeout called directly, not through with_timeout: $! must be timeout's own pid.)
PATH="$(dirname "$vng"):$PATH" timeout --kill-after=30 "$timeout_s" "$vng" "${vng_args[@]}" <"$vng_stdin" >&5 2>&6 &
vpid=$!
# timeout(1) runs in a process group of its own: pass our INT/TERM/HUP on to all of it
# (vng, virtme-run, qemu), or the VM would outlive us.
# shellcheck disable=SC2064
trap "kill -TERM -- -$vpid 2>/dev/null || kill -TERM $vpid 2>/dev/null" INT TERM HUP
rc=0
wait "$vpid" || rc=$?
while kill -0 "$vpid" 2>/dev/null; do # wait was interrupted by a signal: wait for the end
    rc=0
    wait "$vpid" || rc=$?
done
trap - INT TERM HUP
exec 5>&- 6>&-
wait "$outpid" "$errpid" 2>/dev/null || true
log "vm: exit $rc, total $(elapsed "$t0" "$(now)") s (boot + command + shutdown)"
[[ $rc -ne 124 ]] || log "timed out after $timeout_s s"
exit "$rc"

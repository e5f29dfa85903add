#!/usr/bin/env bash
# Run a command with vcan interface(s) up.
#  - native: this kernel has vcan -> vcan-up.sh, then the command runs directly.
#  - vm: it has not -> the command runs as root inside a virtme-ng VM (Debian's kernel, TCG
#    emulation) that sees the host's files read-only, except the --rwdir directories.
# The exit status is the command's (125: setup failed or the VM did not start, 124: --timeout
# expired). In the VM a start failure (vng/QEMU exit before the guest ran its script) is retried
# once, with the boot console logged; the command itself is never retried. On any failure the
# tail of vng's/QEMU's output is printed (logs kept in the run directory).
# Test knobs: TVC_VM_FAIL_FIRST_START=1 (attempt 1 boots a bogus kernel: QEMU fails, exit 255),
# TVC_VM_CONSOLE=1 (log the guest's boot console on every attempt; slower boot).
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
  Env (test knobs): TVC_VM_FAIL_FIRST_START=1 makes the first VM start fail (bogus kernel);
                 TVC_VM_CONSOLE=1 logs the guest's boot console on every attempt.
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
    printf 'status_dir=%q\n' "$run_dir"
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
# First action: tell the host the guest is up and running this script (the run directory is
# on an --rwdir), and leave the script's exit status there at the end.
# If that is impossible the command is not run (exit 125): the host could not tell a start
# failure from a command's failure, and would retry the command.
: 2>/dev/null >"$status_dir/guest-started" ||
    { echo "[with-vcan] cannot write $status_dir in the guest: not running the command" >&2; exit 125; }
trap 'echo $? 2>/dev/null >"$status_dir/guest-exit"' EXIT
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
vng_base=(--disable-kvm --force-9p -m "$memory" --cwd "$cwd")
if [[ -n $cpus ]]; then vng_base+=(--cpus "$cpus"); fi
for d in "${abs_rwdirs[@]}"; do vng_base+=(--rwdir "$d"); done
# Without --rwdir the run directory (markers, logs) is made writable for the guest by itself.
[[ ${#abs_rwdirs[@]} -gt 0 ]] || vng_base+=(--rwdir "$run_dir")
for d in "${abs_rocache[@]}"; do vng_base+=(--rodir "$d"); done
vng_base+=(--exec "bash $(printf '%q' "$script")")

vng_stdin=/dev/stdin
[[ -t 0 ]] || vng_stdin=/dev/null # CI: no usable stdin; give QEMU an empty one
interrupted=0
# Kernel console lines (shown only with the boot console on): logged, kept off the terminal.
console_re='^(\[ *[0-9]+\.[0-9]+\] |Probing EDD|Memory KASLR|Poking KASLR|Decompressing Linux|Parsing ELF|Booting the kernel|early console)'

# run_vm ATTEMPT KERNEL CONSOLE(0|1): one boot; sets vm_rc (vng's exit status), vm_out and
# vm_err (logs of vng's/QEMU's stdout and stderr, which also go to ours as they come).
run_vm() {
    local attempt=$1 kern=$2 console=$3 vpid outpid errpid t0
    local args=("${vng_base[@]}" -r "$kern")
    # --verbose: the guest's boot console goes to vng's stderr (slows the boot under TCG).
    [[ $console -eq 0 ]] || args+=(--verbose)
    vm_out="$run_dir/vm-$attempt.stdout.log"
    vm_err="$run_dir/vm-$attempt.stderr.log"
    rm -f -- "$run_dir/guest-started" "$run_dir/guest-exit"
    : >"$vm_out"
    : >"$vm_err"
    log "vm: booting $kern under TCG (${memory} RAM), rw: ${abs_rwdirs[*]:-none}, cached ro: ${abs_rocache[*]:-none}, TMPDIR=${guest_tmp:-tmpfs in guest RAM}$([[ $console -eq 0 ]] || echo ", boot console logged")"
    # QEMU re-opens /proc/self/fd/{1,2} itself: on a regular file it would start writing at
    # offset 0 over what is already there. Hand it pipes, so any stdout/stderr works (CI logs);
    # tee keeps a copy of each for the diagnostics.
    exec 5> >(tee -a "$vm_out")
    outpid=$!
    if [[ $console -eq 0 ]]; then
        exec 6> >(tee -a "$vm_err" >&2)
    else
        exec 6> >(tee -a "$vm_err" | grep --line-buffered -v -E "$console_re" >&2)
    fi
    errpid=$!
    t0=$(now)
    # (timeout called directly, not through with_timeout: $! must be timeout's own pid.)
    PATH="$(dirname "$vng"):$PATH" timeout --kill-after=30 "$timeout_s" "$vng" "${args[@]}" <"$vng_stdin" >&5 2>&6 &
    vpid=$!
    # timeout(1) runs in a process group of its own: pass our INT/TERM/HUP on to all of it
    # (vng, virtme-run, qemu), or the VM would outlive us.
    # shellcheck disable=SC2064
    trap "interrupted=1; kill -TERM -- -$vpid 2>/dev/null || kill -TERM $vpid 2>/dev/null" INT TERM HUP
    vm_rc=0
    wait "$vpid" || vm_rc=$?
    while kill -0 "$vpid" 2>/dev/null; do # wait was interrupted by a signal: wait for the end
        vm_rc=0
        wait "$vpid" || vm_rc=$?
    done
    trap - INT TERM HUP
    exec 5>&- 6>&-
    wait "$outpid" "$errpid" 2>/dev/null || true
    log "vm: vng exited $vm_rc, total $(elapsed "$t0" "$(now)") s (boot + command + shutdown)"
}

# show_tail: the end of what vng/QEMU (and, when logged, the guest's console) printed.
show_tail() {
    local f n
    for f in "$vm_err" "$vm_out"; do
        [[ -s $f ]] || continue
        n=$([[ $f == "$vm_err" ]] && echo 40 || echo 15)
        log "---- last $n lines of $(basename "$f") (vng/QEMU/guest console; full log: $f)"
        tail -n "$n" -- "$f" | sed 's/^/[with-vcan] | /' >&2
        log "----"
    done
}

attempts=2
attempt=1
while :; do
    kern=$kernel
    console=${TVC_VM_CONSOLE:-0}
    [[ $attempt -eq 1 ]] || console=1 # a retry logs the boot console for the diagnosis
    if [[ $attempt -eq 1 && ${TVC_VM_FAIL_FIRST_START:-0} == 1 ]]; then
        # Test knob: the first start fails in QEMU itself (a "kernel" that is no kernel).
        kern="$run_dir/bogus-vmlinuz"
        echo "not a kernel" >"$kern"
        log "test knob TVC_VM_FAIL_FIRST_START=1: attempt 1 boots the bogus kernel $kern"
    fi
    run_vm "$attempt" "$kern" "$console"
    started=0
    [[ -e $run_dir/guest-started ]] && started=1
    guest_rc=""
    [[ -s $run_dir/guest-exit ]] && guest_rc=$(<"$run_dir/guest-exit")
    if [[ $vm_rc -eq 124 || $vm_rc -eq 137 ]]; then
        if [[ $started -eq 1 ]]; then
            log "error: timed out after $timeout_s s: the guest command was still running (--timeout)"
        else
            log "error: timed out after $timeout_s s: the VM had not started the guest command yet (--timeout)"
        fi
        show_tail
        exit 124
    fi
    if [[ -n $guest_rc ]]; then
        if [[ $guest_rc != "$vm_rc" ]]; then
            log "warning: vng exited $vm_rc but the guest command exited $guest_rc; using the guest's"
        fi
        if [[ $guest_rc -ne 0 ]]; then
            log "the guest command failed: exit $guest_rc (the VM started and ran it)"
            show_tail
        fi
        exit "$guest_rc"
    fi
    if [[ $started -eq 1 ]]; then
        log "error: the VM stopped while the guest command ran: vng/QEMU exited $vm_rc and the guest left no exit status"
        show_tail
        [[ $vm_rc -ne 0 ]] || vm_rc=125
        exit "$vm_rc"
    fi
    log "error: the VM did not start: vng/QEMU exited $vm_rc before the guest ran the command (no $run_dir/guest-started)"
    show_tail
    if [[ $interrupted -eq 1 ]]; then
        log "interrupted: not retrying"
        exit 125
    fi
    if [[ $attempt -ge $attempts ]]; then
        log "error: the VM failed to start $attempts times; giving up (exit 125)"
        exit 125
    fi
    attempt=$((attempt + 1))
    log "retrying the VM start once (attempt $attempt of $attempts, boot console logged); the command itself is never retried"
done

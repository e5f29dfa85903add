//! Real-time setup of the loop thread: SCHED_FIFO at a configured priority (the
//! `thread-priority` crate), pinned to a CPU, memory locked (`mlockall`), the stack
//! prefaulted, and a zero-latency PM QoS request (`/dev/cpu_dma_latency`, as cyclictest
//! makes) so that idle CPUs stay in shallow idle states, so the cycle never waits for the
//! scheduler's fairness, a page fault, a migration or a deep C-state exit. Each step is best effort: what the process may not do (no CAP_SYS_NICE,
//! RLIMIT_MEMLOCK too low, a CPU that does not exist) becomes a warning in the status,
//! and the loop runs on at whatever it obtained. Call [`apply`] on the loop thread itself.

use std::hint::black_box;

use serde::Serialize;
use thread_priority::{
    thread_native_id, thread_schedule_policy_param, RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
    ThreadSchedulePolicy,
};

/// What real-time treatment the loop thread asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1..=99; `None` stays at normal (SCHED_OTHER) priority.
    pub priority: Option<u8>,
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
    /// Lock all current and future memory of the process (`mlockall`).
    pub lock_memory: bool,
    /// Sleep to this long before each deadline and spin the rest, µs (0: sleep all the way).
    pub busy_wait_us: u64,
    /// Bytes of stack touched before the loop so that it never page-faults on it.
    pub prefault_stack_bytes: usize,
    /// Hold a zero CPU wake-up latency request (`/dev/cpu_dma_latency`) while the guard lives.
    pub zero_cpu_wakeup_latency: bool,
}

impl RtRequest {
    /// No real-time treatment at all (tests, the stepped clock).
    pub const NONE: RtRequest = RtRequest {
        priority: None,
        cpu: None,
        lock_memory: false,
        busy_wait_us: 0,
        prefault_stack_bytes: 0,
        zero_cpu_wakeup_latency: false,
    };
}

/// What must live as long as the loop: the open PM QoS request (closing it withdraws it).
#[derive(Debug)]
pub struct RtGuard {
    _pm_qos: Option<std::fs::File>,
}

/// What the thread obtained.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RtObtained {
    /// Scheduling policy now in force: `SCHED_FIFO`, `SCHED_OTHER`...
    pub policy: String,
    /// Its static priority (0 for SCHED_OTHER).
    pub priority: i32,
    /// The CPU the thread is pinned to, if pinning succeeded.
    pub cpu: Option<usize>,
    /// `mlockall` succeeded.
    pub memory_locked: bool,
    /// Stack bytes prefaulted.
    pub stack_prefaulted_bytes: usize,
    /// A zero CPU wake-up latency is requested (PM QoS) for the run.
    pub zero_cpu_wakeup_latency: bool,
}

/// What was asked, what was obtained, and why anything asked was not.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RtStatus {
    /// The request.
    pub requested: RtRequest,
    /// The result.
    pub obtained: RtObtained,
    /// One sentence per thing asked and not obtained, with what to do about it.
    pub warnings: Vec<String>,
}

/// Most stack prefaulted, to keep a typo from overflowing the thread's stack.
pub const MAX_PREFAULT_STACK_BYTES: usize = 4 << 20;

/// Apply `request` to the calling thread; keep the guard until the loop ends. Never fails:
/// see [`RtStatus::warnings`].
pub fn apply(request: &RtRequest) -> (RtStatus, RtGuard) {
    let mut warnings = Vec::new();
    let pm_qos = if request.zero_cpu_wakeup_latency { request_zero_wakeup_latency(&mut warnings) } else { None };
    let memory_locked = request.lock_memory && lock_memory(&mut warnings);
    let cpu = request.cpu.and_then(|cpu| pin_to(cpu, &mut warnings).then_some(cpu));
    if let Some(priority) = request.priority {
        set_fifo(priority, &mut warnings);
    }
    let stack_prefaulted_bytes = request.prefault_stack_bytes.min(MAX_PREFAULT_STACK_BYTES);
    if stack_prefaulted_bytes > 0 {
        prefault_stack(stack_prefaulted_bytes);
    }
    let (policy, priority) = current_policy();
    let zero_cpu_wakeup_latency = pm_qos.is_some();
    let status = RtStatus {
        requested: *request,
        obtained: RtObtained { policy, priority, cpu, memory_locked, stack_prefaulted_bytes, zero_cpu_wakeup_latency },
        warnings,
    };
    (status, RtGuard { _pm_qos: pm_qos })
}

/// Ask PM QoS for a zero CPU wake-up latency: write a binary 0 to /dev/cpu_dma_latency and
/// keep it open (the kernel honours the request while the file is open).
fn request_zero_wakeup_latency(warnings: &mut Vec<String>) -> Option<std::fs::File> {
    use std::io::Write;
    let opened = std::fs::OpenOptions::new().write(true).open("/dev/cpu_dma_latency");
    match opened.and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|()| f)) {
        Ok(f) => Some(f),
        Err(e) => {
            warnings.push(format!(
                "cannot request zero CPU wake-up latency through /dev/cpu_dma_latency ({e}): idle CPUs may \
                 sleep deeply and wake late; run as root"
            ));
            None
        }
    }
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

fn lock_memory(warnings: &mut Vec<String>) -> bool {
    // SAFETY: plain syscall with flag arguments.
    let ok = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    if !ok {
        warnings.push(format!(
            "mlockall failed ({}): memory is not locked and the loop may page-fault; \
             run as root, grant CAP_IPC_LOCK, or raise the memlock limit (ulimit -l unlimited)",
            errno_text()
        ));
    }
    ok
}

fn pin_to(cpu: usize, warnings: &mut Vec<String>) -> bool {
    let cpus = std::thread::available_parallelism().map_or(1, usize::from);
    if cpu >= libc::CPU_SETSIZE as usize {
        warnings.push(format!("cpu {cpu} does not exist (this machine has {cpus}): the loop thread is not pinned"));
        return false;
    }
    // SAFETY: cpu_set_t is plain data; CPU_SET stays in bounds (checked above);
    // sched_setaffinity(0, ...) affects the calling thread only.
    let ok = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    };
    if !ok {
        warnings.push(format!(
            "cannot pin the loop thread to cpu {cpu} ({}; this machine has {cpus} CPUs, allowed ones are in \
             /proc/self/status Cpus_allowed_list): it runs unpinned",
            errno_text()
        ));
    }
    ok
}

fn set_fifo(priority: u8, warnings: &mut Vec<String>) {
    let value = match ThreadPriorityValue::try_from(priority) {
        Ok(v) if priority >= 1 => v,
        _ => {
            warnings.push(format!("SCHED_FIFO priority {priority} is out of range 1..=99: running at normal priority"));
            return;
        }
    };
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    if let Err(e) = thread_priority::set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        policy,
    ) {
        let why = match e {
            thread_priority::Error::OS(code) => std::io::Error::from_raw_os_error(code).to_string(),
            other => format!("{other:?}"),
        };
        warnings.push(format!(
            "SCHED_FIFO priority {priority} refused ({why}): running at normal priority; run as root, grant \
             CAP_SYS_NICE (setcap cap_sys_nice+ep tvc-hil), or allow rtprio in /etc/security/limits.conf"
        ));
    }
}

/// Move the calling thread (and the threads it creates from now on) off `cpu`, onto every
/// other CPU it may use: the loop's helpers (log writer, stand-in) then never share the
/// loop's core. Returns whether it did (not with a single allowed CPU).
pub fn keep_off_cpu(cpu: usize) -> bool {
    if cpu >= libc::CPU_SETSIZE as usize {
        return false;
    }
    // SAFETY: cpu_set_t is plain data; CPU_* stay in bounds (checked above and by the loop
    // bound); the calls affect the calling thread only.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return false;
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) == 0 {
            return false;
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// The calling thread's policy name and static priority.
pub fn current_policy() -> (String, i32) {
    match thread_schedule_policy_param(thread_native_id()) {
        Ok((policy, params)) => {
            let name = match policy {
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo) => "SCHED_FIFO",
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::RoundRobin) => "SCHED_RR",
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Deadline) => "SCHED_DEADLINE",
                ThreadSchedulePolicy::Normal(n) => match n {
                    thread_priority::NormalThreadSchedulePolicy::Batch => "SCHED_BATCH",
                    thread_priority::NormalThreadSchedulePolicy::Idle => "SCHED_IDLE",
                    _ => "SCHED_OTHER",
                },
            };
            (name.to_string(), params.sched_priority)
        }
        Err(_) => ("unknown".to_string(), 0),
    }
}

/// Touch `bytes` of stack below this frame so the pages exist before the loop needs them.
#[inline(never)]
fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 64 * 1024;
    fn touch(left: usize) {
        let mut page = [0u8; CHUNK];
        black_box(&mut page);
        if left > CHUNK {
            touch(left - CHUNK);
        }
        black_box(&page);
    }
    touch(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nothing asked, nothing changed, nothing to warn about.
    #[test]
    fn an_empty_request_changes_nothing() {
        let before = current_policy();
        let status = std::thread::spawn(|| apply(&RtRequest::NONE).0).join().unwrap();
        assert!(status.warnings.is_empty(), "{:?}", status.warnings);
        assert_eq!(status.obtained.cpu, None);
        assert!(!status.obtained.memory_locked);
        assert_eq!((status.obtained.policy.clone(), status.obtained.priority), before);
    }

    /// Out-of-range requests are refused with a reason, not a panic, and the thread
    /// stays at normal priority.
    #[test]
    fn impossible_requests_become_warnings() {
        let request = RtRequest { priority: Some(0), cpu: Some(100_000), ..RtRequest::NONE };
        let status = std::thread::spawn(move || apply(&request).0).join().unwrap();
        assert_eq!(status.warnings.len(), 2, "{:?}", status.warnings);
        assert!(status.warnings.iter().any(|w| w.contains("priority 0 is out of range")));
        assert!(status.warnings.iter().any(|w| w.contains("cpu 100000")));
        assert_eq!(status.obtained.policy, "SCHED_OTHER");
        assert_eq!(status.obtained.cpu, None);
    }

    /// Whatever the privileges: either the thread is SCHED_FIFO at the asked priority, or a
    /// warning says why not. Pinning to CPU 0 (always present) and the PM QoS request work
    /// or warn likewise.
    #[test]
    fn fifo_and_pinning_are_obtained_or_explained() {
        let request = RtRequest {
            priority: Some(10),
            cpu: Some(0),
            prefault_stack_bytes: 256 * 1024,
            zero_cpu_wakeup_latency: true,
            ..RtRequest::NONE
        };
        let status = std::thread::spawn(move || apply(&request).0).join().unwrap();
        let pm_qos = status.obtained.zero_cpu_wakeup_latency;
        assert!(pm_qos || status.warnings.iter().any(|w| w.contains("cpu_dma_latency")), "{status:?}");
        let fifo = status.obtained.policy == "SCHED_FIFO" && status.obtained.priority == 10;
        assert!(fifo || status.warnings.iter().any(|w| w.contains("SCHED_FIFO")), "{status:?}");
        assert!(status.obtained.cpu == Some(0) || status.warnings.iter().any(|w| w.contains("pin")), "{status:?}");
        assert_eq!(status.obtained.stack_prefaulted_bytes, 256 * 1024);
    }

    /// With two or more CPUs allowed, a thread moved off CPU 0 runs on the others only; with
    /// one, nothing changes.
    #[test]
    fn keep_off_cpu_leaves_the_other_cpus() {
        let allowed =
            |set: &libc::cpu_set_t| (0..64).filter(|&c| unsafe { libc::CPU_ISSET(c, set) }).collect::<Vec<_>>();
        let (before, moved, after) = std::thread::spawn(move || {
            let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
            unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
            let before = allowed(&set);
            let moved = keep_off_cpu(before[0]);
            unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
            (before, moved, allowed(&set))
        })
        .join()
        .unwrap();
        if before.len() >= 2 {
            assert!(moved);
            assert_eq!(after, before[1..].to_vec());
        } else {
            assert!(!moved);
            assert_eq!(after, before);
        }
    }
}

//! Facts about the machine a run executed on, recorded in `summary.json` so a report read
//! later (or elsewhere) can say whether the latency figures came from a PREEMPT_RT kernel,
//! which CPU, and which frequency governor: the things that explain most of a latency tail.

use std::ffi::CStr;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// Shown for a fact the machine would not tell.
pub const UNKNOWN: &str = "unknown";

/// The `machine` record of `summary.json` (docs/run-directory.md).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MachineFacts {
    /// `uname -r`.
    pub kernel_release: String,
    /// `uname -v` (carries `PREEMPT_RT` on real-time kernels).
    pub kernel_version: String,
    /// The kernel is a fully preemptible real-time one.
    pub preempt_rt: bool,
    /// The CPU's model name from /proc/cpuinfo.
    pub cpu_model: String,
    /// CPUs online (0 when unknown).
    pub cpus: usize,
    /// cpufreq scaling governor of CPU 0; `None` without cpufreq (VMs, some boards).
    pub governor: Option<String>,
    /// `uname -n`.
    pub hostname: String,
}

impl MachineFacts {
    /// Read the facts of this machine. Never fails: what cannot be read becomes
    /// [`UNKNOWN`], 0 or `None`, because a missing fact must not stop a run.
    pub fn read() -> MachineFacts {
        let uts = uname();
        let (kernel_release, kernel_version, hostname) = match &uts {
            Some(u) => (u.release.clone(), u.version.clone(), u.nodename.clone()),
            None => (UNKNOWN.to_string(), UNKNOWN.to_string(), UNKNOWN.to_string()),
        };
        let cpuinfo = read_text("/proc/cpuinfo");
        let realtime = read_text("/sys/kernel/realtime");
        let governor = read_text("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor");
        MachineFacts {
            preempt_rt: is_preempt_rt(realtime.as_deref(), &kernel_version),
            kernel_release,
            kernel_version,
            cpu_model: cpuinfo.as_deref().and_then(cpu_model_from_cpuinfo).unwrap_or_else(|| UNKNOWN.to_string()),
            cpus: online_cpus().or_else(|| cpuinfo.as_deref().and_then(cpu_count_from_cpuinfo)).unwrap_or(0),
            governor: governor.as_deref().and_then(parse_governor),
            hostname,
        }
    }
}

fn read_text(path: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

struct Uname {
    release: String,
    version: String,
    nodename: String,
}

fn uname() -> Option<Uname> {
    // SAFETY: utsname is plain old data; uname fills it with NUL-terminated strings.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return None;
    }
    Some(Uname { release: c_field(&u.release), version: c_field(&u.version), nodename: c_field(&u.nodename) })
}

/// A NUL-terminated `utsname` field as text (lossy, never past the array's end).
fn c_field(field: &[libc::c_char]) -> String {
    let bytes: Vec<u8> = field.iter().map(|&c| c as u8).collect();
    match CStr::from_bytes_until_nul(&bytes) {
        Ok(s) => s.to_string_lossy().trim().to_string(),
        Err(_) => String::from_utf8_lossy(&bytes).trim().to_string(),
    }
}

fn online_cpus() -> Option<usize> {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).ok().filter(|&n| n > 0)
}

/// PREEMPT_RT kernels expose /sys/kernel/realtime = 1 (mainline since 6.12 and the RT
/// patch set); older RT builds only say so in `uname -v`.
pub fn is_preempt_rt(sys_kernel_realtime: Option<&str>, kernel_version: &str) -> bool {
    sys_kernel_realtime.is_some_and(|s| s.trim() == "1") || kernel_version.contains("PREEMPT_RT")
}

/// The CPU model from /proc/cpuinfo text: `model name` on x86, else the keys other
/// architectures use (`cpu model` on MIPS, `Model`/`Hardware` on ARM boards, `cpu` on POWER).
pub fn cpu_model_from_cpuinfo(text: &str) -> Option<String> {
    ["model name", "cpu model", "Model", "Hardware", "cpu"]
        .iter()
        .find_map(|wanted| cpuinfo_fields(text).find(|(key, value)| key == wanted && !value.is_empty()))
        .map(|(_, value)| value.to_string())
}

/// The number of `processor` entries in /proc/cpuinfo text.
pub fn cpu_count_from_cpuinfo(text: &str) -> Option<usize> {
    let n = cpuinfo_fields(text).filter(|(key, _)| *key == "processor").count();
    (n > 0).then_some(n)
}

/// The governor from `scaling_governor`'s content; `None` when empty.
pub fn parse_governor(text: &str) -> Option<String> {
    let g = text.trim();
    (!g.is_empty()).then(|| g.to_string())
}

/// `key : value` lines, both trimmed.
fn cpuinfo_fields(text: &str) -> impl Iterator<Item = (&str, &str)> {
    text.lines().filter_map(|line| line.split_once(':')).map(|(k, v)| (k.trim(), v.trim()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const X86: &str = "processor\t: 0\nvendor_id\t: GenuineIntel\ncpu family\t: 6\n\
        model\t\t: 85\nmodel name\t: Intel(R) Xeon(R) Gold 6230 CPU @ 2.10GHz\ncpu MHz\t\t: 2100.000\n\
        cpu cores\t: 1\n\nprocessor\t: 1\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Gold 6230 CPU @ 2.10GHz\n";

    // A Raspberry Pi 4 (aarch64): no `model name`, the board in `Model`.
    const PI: &str = "processor\t: 0\nBogoMIPS\t: 108.00\nCPU implementer\t: 0x41\nCPU part\t: 0xd08\n\n\
        processor\t: 1\nBogoMIPS\t: 108.00\n\nprocessor\t: 2\n\nprocessor\t: 3\n\n\
        Revision\t: c03114\nModel\t\t: Raspberry Pi 4 Model B Rev 1.4\n";

    #[test]
    fn x86_model_name_and_count() {
        assert_eq!(cpu_model_from_cpuinfo(X86).as_deref(), Some("Intel(R) Xeon(R) Gold 6230 CPU @ 2.10GHz"));
        assert_eq!(cpu_count_from_cpuinfo(X86), Some(2));
    }

    #[test]
    fn arm_board_model_and_count() {
        assert_eq!(cpu_model_from_cpuinfo(PI).as_deref(), Some("Raspberry Pi 4 Model B Rev 1.4"));
        assert_eq!(cpu_count_from_cpuinfo(PI), Some(4));
    }

    #[test]
    fn cpuinfo_without_model_or_processors() {
        assert_eq!(cpu_model_from_cpuinfo("flags : fpu vme\nmodel name\t:\n"), None);
        assert_eq!(cpu_count_from_cpuinfo(""), None);
    }

    #[test]
    fn preempt_rt_from_sysfs_or_version() {
        let stock = "#1 SMP PREEMPT_DYNAMIC Debian 6.1.129-1 (2025-03-06)";
        let rt = "#1 SMP PREEMPT_RT Debian 6.1.129-1 (2025-03-06)";
        assert!(!is_preempt_rt(None, stock));
        assert!(!is_preempt_rt(Some("0\n"), stock));
        assert!(is_preempt_rt(Some("1\n"), stock));
        assert!(is_preempt_rt(None, rt));
    }

    #[test]
    fn governor_trimmed_or_none() {
        assert_eq!(parse_governor("performance\n").as_deref(), Some("performance"));
        assert_eq!(parse_governor(" \n"), None);
    }

    #[test]
    fn utsname_field_stops_at_nul() {
        let field: Vec<libc::c_char> = b"6.1.0-rt\0garbage".iter().map(|&b| b as libc::c_char).collect();
        assert_eq!(c_field(&field), "6.1.0-rt");
        // No NUL at all: the whole array, not past it.
        let full: Vec<libc::c_char> = b"abc".iter().map(|&b| b as libc::c_char).collect();
        assert_eq!(c_field(&full), "abc");
    }

    #[test]
    fn read_on_this_machine_fills_the_uname_fields() {
        let facts = MachineFacts::read();
        // Any Linux answers uname; compare with the kernel's own files, read independently.
        let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap();
        assert_eq!(facts.kernel_release, release.trim());
        let hostname = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
        assert_eq!(facts.hostname, hostname.trim());
        assert!(facts.cpus >= 1);
        let json = serde_json::to_string(&facts).unwrap();
        assert_eq!(serde_json::from_str::<MachineFacts>(&json).unwrap(), facts);
    }
}

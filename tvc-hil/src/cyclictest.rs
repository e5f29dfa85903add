//! cyclictest (rt-tests), run beside the loop with the same period, priority, duration and
//! CPU: the operating system's own wake-up latency floor, which the loop's figures are
//! judged against. Its histogram output is parsed into `cyclictest.json`
//! (docs/run-directory.md).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub use report::schema::{CyclictestResult, LatencyUs};

/// How cyclictest is run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CyclictestParams {
    /// The executable (`cyclictest`, looked up on PATH).
    pub program: PathBuf,
    /// Wake-up interval, µs (the loop's period).
    pub period_us: u64,
    /// SCHED_FIFO priority 1..=99; `None` runs SCHED_OTHER, like a loop that got no RT priority.
    pub priority: Option<u8>,
    /// Run length, s.
    pub duration_s: u64,
    /// CPU to pin the measuring thread to.
    pub cpu: Option<usize>,
    /// Histogram range, µs: longer latencies are only counted as overflows.
    pub histogram_max_us: u64,
}

impl CyclictestParams {
    /// The loop's settings, with a histogram ten periods wide (a latency past that is an
    /// overrun anyway, and its exact size is still in cyclictest's max).
    pub fn new(period_us: u64, priority: Option<u8>, duration_s: u64, cpu: Option<usize>) -> Self {
        CyclictestParams {
            program: PathBuf::from("cyclictest"),
            period_us,
            priority,
            duration_s,
            cpu,
            histogram_max_us: period_us.saturating_mul(10).max(100),
        }
    }

    /// Arguments: one thread (`-t1`), memory locked (`-m`), absolute deadlines (the default),
    /// a histogram (`-h`) and only the summary (`-q`).
    pub fn args(&self) -> Vec<String> {
        let mut args = vec!["-m".to_string(), "-t1".to_string()];
        match self.priority {
            Some(p) => args.extend(["-p".to_string(), p.to_string()]),
            // Not `-p 0`: rt-tests 2.4 still runs its thread SCHED_FIFO then (at priority 2).
            None => args.push("--policy=other".to_string()),
        }
        args.extend([
            "-i".to_string(),
            self.period_us.to_string(),
            "-D".to_string(),
            self.duration_s.to_string(),
            "-h".to_string(),
            self.histogram_max_us.to_string(),
            "-q".to_string(),
        ]);
        if let Some(cpu) = self.cpu {
            args.extend(["-a".to_string(), cpu.to_string()]);
        }
        args
    }

    /// The command as a shell would show it.
    pub fn command_line(&self) -> String {
        std::iter::once(self.program.display().to_string()).chain(self.args()).collect::<Vec<_>>().join(" ")
    }

    fn check(&self) -> Result<(), String> {
        // cyclictest -i 0 spins forever, ignoring -D.
        if self.period_us == 0 {
            return Err("period must be at least 1 us".into());
        }
        if self.duration_s == 0 {
            return Err("duration must be at least 1 s".into());
        }
        if self.histogram_max_us == 0 {
            return Err("histogram range must be at least 1 us".into());
        }
        match self.priority {
            Some(p) if !(1..=99).contains(&p) => Err(format!("priority must be 1..=99 (SCHED_FIFO), got {p}")),
            _ => Ok(()),
        }
    }
}

/// What cyclictest's `-h` output says.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CyclictestOutput {
    /// Non-empty buckets `[us, count]`, increasing.
    pub histogram_us: Vec<(u64, u64)>,
    /// Buckets printed (the histogram's range, µs).
    pub buckets: u64,
    /// `# Histogram Overflows`.
    pub overflows: u64,
    /// `# Min Latencies`.
    pub min: Option<u64>,
    /// `# Avg Latencies` (cyclictest prints it truncated to whole µs).
    pub avg: Option<u64>,
    /// `# Max Latencies`.
    pub max: Option<u64>,
}

/// Parse cyclictest's `-q -h N` output of one thread: `NNNNNN CCCCCC` bucket lines, then
/// `# Total:`, `# Min Latencies:`, `# Avg Latencies:`, `# Max Latencies:`,
/// `# Histogram Overflows:`. Other lines (notices, warnings) are skipped.
pub fn parse_output(text: &str) -> Result<CyclictestOutput, String> {
    let mut out = CyclictestOutput::default();
    let mut total = None;
    let mut buckets = std::collections::BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        let lineno = n + 1;
        if line.starts_with(|c: char| c.is_ascii_digit()) {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let [us, count] = fields[..] else {
                return Err(format!(
                    "line {lineno}: expected `bucket count` of one thread, got {} fields: {line:?}",
                    fields.len()
                ));
            };
            let us: u64 = us.parse().map_err(|_| format!("line {lineno}: bad bucket {us:?}"))?;
            let count: u64 = count.parse().map_err(|_| format!("line {lineno}: bad count {count:?}"))?;
            if buckets.insert(us, count).is_some() {
                return Err(format!("line {lineno}: bucket {us} appears twice"));
            }
        } else if let Some(rest) = line.strip_prefix('#') {
            let Some((key, value)) = rest.split_once(':') else { continue };
            let slot = match key.trim() {
                "Total" => &mut total,
                "Min Latencies" => &mut out.min,
                "Avg Latencies" => &mut out.avg,
                "Max Latencies" => &mut out.max,
                "Histogram Overflows" => {
                    let mut v = None;
                    parse_first(value, &mut v).map_err(|e| format!("line {lineno}: {e}"))?;
                    out.overflows = v.unwrap_or(0);
                    continue;
                }
                _ => continue,
            };
            parse_first(value, slot).map_err(|e| format!("line {lineno}: {e}"))?;
        }
    }
    if buckets.is_empty() {
        return Err("no histogram lines (was cyclictest run with -h?)".into());
    }
    out.buckets = buckets.keys().next_back().map_or(0, |&last| last.saturating_add(1));
    out.histogram_us = buckets.into_iter().filter(|&(_, c)| c > 0).collect();
    let sum = out.histogram_us.iter().fold(0u64, |n, &(_, c)| n.saturating_add(c));
    if let Some(total) = total {
        if total != sum {
            return Err(format!("the buckets add up to {sum} but `# Total` says {total}"));
        }
    }
    Ok(out)
}

/// The first whitespace-separated number of a `# Key: v1 v2 ...` line (thread 0's).
fn parse_first(value: &str, slot: &mut Option<u64>) -> Result<(), String> {
    if let Some(first) = value.split_whitespace().next() {
        *slot = Some(first.parse().map_err(|_| format!("bad number {first:?}"))?);
    }
    Ok(())
}

/// Figures from parsed output. Percentiles are the smallest bucket at which the cumulative
/// count reaches ⌈q·n⌉ ([`report::figures::quantile_rank`], n counting the overflows). A percentile that falls among the
/// overflows is reported as the histogram's range, a lower bound: that errs against the
/// loop in the loop-vs-cyclictest ratio, never for it.
pub fn latency(out: &CyclictestOutput) -> LatencyUs {
    // Saturating: corrupt counts must not overflow into a panic.
    let in_range = out.histogram_us.iter().fold(0u64, |n, &(_, c)| n.saturating_add(c));
    let count = in_range.saturating_add(out.overflows);
    if count == 0 {
        return LatencyUs::default();
    }
    let quantile = |q: f64| {
        let target = report::figures::quantile_rank(count, q);
        let mut cumulative = 0;
        for &(us, c) in &out.histogram_us {
            cumulative = u64::saturating_add(cumulative, c);
            if cumulative >= target {
                return us;
            }
        }
        out.buckets
    };
    let first = out.histogram_us.first().map_or(out.buckets, |&(us, _)| us);
    let last = if out.overflows > 0 { out.buckets } else { out.histogram_us.last().map_or(0, |&(us, _)| us) };
    // Buckets are whole µs, truncated, as cyclictest sums them: with no overflow the
    // histogram's mean is cyclictest's own mean, unrounded.
    let hist_mean = if in_range > 0 {
        out.histogram_us.iter().map(|&(us, c)| us as f64 * c as f64).sum::<f64>() / in_range as f64
    } else {
        0.0
    };
    let avg = match (out.overflows, out.avg) {
        (0, _) | (_, None) => hist_mean,
        (_, Some(avg)) => avg as f64,
    };
    LatencyUs {
        count,
        min: out.min.unwrap_or(first),
        avg,
        p50: quantile(0.5),
        p99: quantile(0.99),
        p999: quantile(0.999),
        max: out.max.unwrap_or(last),
    }
}

fn unavailable(params: &CyclictestParams, error: String) -> CyclictestResult {
    CyclictestResult {
        available: false,
        command: params.command_line(),
        period_us: params.period_us,
        priority: params.priority,
        duration_s: params.duration_s,
        cpu: params.cpu,
        latency_us: None,
        histogram_us: Vec::new(),
        overflows: 0,
        error: Some(error),
        when: None,
    }
}

/// The result of a run whose output was `stdout`.
pub fn from_output(params: &CyclictestParams, stdout: &str) -> CyclictestResult {
    match parse_output(stdout) {
        Ok(out) => CyclictestResult {
            available: true,
            command: params.command_line(),
            period_us: params.period_us,
            priority: params.priority,
            duration_s: params.duration_s,
            cpu: params.cpu,
            latency_us: Some(latency(&out)),
            histogram_us: out.histogram_us,
            overflows: out.overflows,
            error: None,
            when: None,
        },
        Err(e) => unavailable(params, format!("cannot read cyclictest's output: {e}")),
    }
}

/// Grace beyond the run's duration before a cyclictest that has not ended is killed.
const GRACE: Duration = Duration::from_secs(30);

/// Run cyclictest and wait for it (blocks for about `duration_s`). Never fails: a missing
/// binary, a refused priority or unreadable output give `available: false` and the reason.
pub fn run(params: &CyclictestParams) -> CyclictestResult {
    if let Err(e) = params.check() {
        return unavailable(params, e);
    }
    let mut child = match Command::new(&params.program)
        .args(params.args())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let error = format!("{} not found (install rt-tests): {e}", params.program.display());
            return unavailable(params, error);
        }
        Err(e) => return unavailable(params, format!("cannot start {}: {e}", params.program.display())),
    };
    // Read both pipes while waiting: a 10000-bucket histogram is larger than a pipe's buffer.
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut pipe) = pipe {
                let mut bytes = Vec::new();
                let _ = pipe.read_to_end(&mut bytes);
                text = String::from_utf8_lossy(&bytes).into_owned();
            }
            text
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let deadline = Instant::now() + Duration::from_secs(params.duration_s) + GRACE;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Ok(status),
            Ok(None) if Instant::now() >= deadline => {
                let _ = child.kill();
                let _ = child.wait();
                break Err(format!("cyclictest had not ended {} s after its duration; killed", GRACE.as_secs()));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => break Err(format!("cannot wait for cyclictest: {e}")),
        }
    };
    let stdout = stdout.join().unwrap_or_default();
    let stderr = stderr.join().unwrap_or_default();
    match status {
        Err(e) => unavailable(params, e),
        Ok(status) if !status.success() => {
            let said = excerpt(if stderr.trim().is_empty() { &stdout } else { &stderr });
            unavailable(params, format!("cyclictest failed ({status}): {said}"))
        }
        Ok(_) => from_output(params, &stdout),
    }
}

/// The last few non-empty lines of a program's message (its usage text comes first).
fn excerpt(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let start = lines.len().saturating_sub(4);
    let joined = lines[start..].join(" / ");
    if joined.is_empty() {
        "no message".into()
    } else {
        joined
    }
}

/// Write `dir/cyclictest.json`.
pub fn write_json(dir: &Path, result: &CyclictestResult) -> std::io::Result<()> {
    let path = dir.join("cyclictest.json");
    let text = serde_json::to_string_pretty(result).map_err(std::io::Error::other)?;
    std::fs::write(&path, text + "\n")
        .map_err(|e| std::io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `cyclictest -m -t1 -p 80 -i 1000 -D 2 -h 1000 -q -a 1`, captured on the 2-core
    /// development VM (stock 6.18 PREEMPT_DYNAMIC kernel).
    const REAL: &str = include_str!("../tests/data/cyclictest-p80-i1000-D2-h1000.txt");
    /// Same without `-a`, with `-h 400`: five samples past the histogram's range.
    const REAL_OVERFLOWS: &str = include_str!("../tests/data/cyclictest-p80-i1000-D2-h400-overflows.txt");

    // Expected figures of the captured files were computed with awk over the files
    // (cumulative bucket counts against ceil(q*n), n = buckets + overflows), not by this parser.
    #[test]
    fn real_output_without_overflows() {
        let out = parse_output(REAL).unwrap();
        assert_eq!(out.buckets, 1000);
        assert_eq!(out.overflows, 0);
        assert_eq!((out.min, out.avg, out.max), (Some(15), Some(21), Some(261)));
        let l = latency(&out);
        assert_eq!(l.count, 2000);
        assert_eq!((l.min, l.p50, l.p99, l.p999, l.max), (15, 20, 37, 180, 261));
        // awk: sum(us*count)/sum(count) = 21.425; cyclictest prints it truncated as 21.
        assert!((l.avg - 21.425).abs() < 1e-9, "{}", l.avg);
    }

    #[test]
    fn real_output_with_overflows() {
        let out = parse_output(REAL_OVERFLOWS).unwrap();
        assert_eq!((out.buckets, out.overflows), (400, 5));
        let l = latency(&out);
        assert_eq!(l.count, 2000);
        assert_eq!((l.min, l.p50, l.p99, l.max), (16, 28, 119, 864));
        // The 1998th of 2000 samples is among the 5 overflows (only 1995 in range).
        assert_eq!(l.p999, 400);
        // With overflows the histogram's mean misses them: cyclictest's own is used.
        assert_eq!(l.avg, 35.0);
        assert_eq!(out.histogram_us.first(), Some(&(16, 1)));
        assert_eq!(out.histogram_us.last(), Some(&(176, 1)));
    }

    /// 1000 samples in buckets 1..=10 µs, counts 100,100,400,100,100,50,50,50,41,9:
    /// cumulative 100,200,600,700,800,850,900,950,991,1000.
    fn hand_made() -> String {
        let counts = [0u64, 100, 100, 400, 100, 100, 50, 50, 50, 41, 9];
        let mut s = String::from("# /dev/cpu_dma_latency set to 0us\n# Histogram\n");
        for (us, c) in counts.iter().enumerate() {
            s += &format!("{us:06} {c:06}\n");
        }
        s += "# Total: 000001000\n# Min Latencies: 00001\n# Avg Latencies: 00004\n# Max Latencies: 00010\n";
        s += "# Histogram Overflows: 00000\n# Histogram Overflow at cycle number:\n# Thread 0:\n";
        s
    }

    #[test]
    fn hand_made_percentiles() {
        let l = latency(&parse_output(&hand_made()).unwrap());
        // p50: target 500, first cumulative >= 500 is 600 at 3 us.
        assert_eq!(l.p50, 3);
        // p99: target 990, 991 at 9 us. p99.9: target 999, 1000 at 10 us.
        assert_eq!((l.p99, l.p999), (9, 10));
        assert_eq!((l.count, l.min, l.max), (1000, 1, 10));
        // mean = (100*1+100*2+400*3+100*4+100*5+50*6+50*7+50*8+41*9+9*10)/1000 = 3909/1000.
        assert!((l.avg - 3.909).abs() < 1e-12);
    }

    #[test]
    fn percentile_exactly_on_a_boundary() {
        // 2 samples at 5 us, 2 at 7 us: p50 target 2 is reached at 5 (not 7).
        let out = CyclictestOutput { histogram_us: vec![(5, 2), (7, 2)], buckets: 10, ..Default::default() };
        let l = latency(&out);
        assert_eq!((l.p50, l.p99, l.min, l.max), (5, 7, 5, 7));
    }

    #[test]
    fn bad_output_is_an_error_not_a_panic() {
        assert!(parse_output("").unwrap_err().contains("no histogram"));
        assert!(parse_output("000001 000002 000003\n").unwrap_err().contains("one thread"));
        assert!(parse_output("000001 12x\n").unwrap_err().contains("bad count"));
        let mismatch = "000001 000002\n# Total: 000000003\n";
        assert!(parse_output(mismatch).unwrap_err().contains("`# Total` says 3"));
        assert!(parse_output("000001 000002\n# Max Latencies: abc\n").unwrap_err().contains("bad number"));
    }

    #[test]
    fn command_line_follows_the_spec() {
        let p = CyclictestParams::new(1000, Some(80), 10, Some(1));
        assert_eq!(p.command_line(), "cyclictest -m -t1 -p 80 -i 1000 -D 10 -h 10000 -q -a 1");
        let p = CyclictestParams::new(500, None, 3, None);
        assert_eq!(p.command_line(), "cyclictest -m -t1 --policy=other -i 500 -D 3 -h 5000 -q");
    }

    #[test]
    fn missing_binary_is_reported() {
        let mut p = CyclictestParams::new(1000, Some(80), 1, None);
        p.program = PathBuf::from("/nonexistent/cyclictest");
        let r = run(&p);
        assert!(!r.available);
        assert!(r.error.as_deref().unwrap().contains("not found (install rt-tests)"), "{:?}", r.error);
        assert!(r.latency_us.is_none());
    }

    #[test]
    fn failing_binary_is_reported_with_its_message() {
        // `false` stands in for a cyclictest that is refused its priority.
        let mut p = CyclictestParams::new(1000, Some(80), 1, None);
        p.program = PathBuf::from("false");
        let r = run(&p);
        assert!(!r.available);
        assert!(r.error.as_deref().unwrap().starts_with("cyclictest failed (exit status: 1)"), "{:?}", r.error);
    }

    #[test]
    fn bad_parameters_are_refused_before_running() {
        for (p, why) in [
            (CyclictestParams::new(0, None, 1, None), "period"),
            (CyclictestParams::new(1000, None, 0, None), "duration"),
            (CyclictestParams::new(1000, Some(0), 1, None), "priority"),
            (CyclictestParams::new(1000, Some(100), 1, None), "priority"),
        ] {
            let r = run(&p);
            assert!(!r.available && r.error.as_deref().unwrap().contains(why), "{p:?}: {:?}", r.error);
        }
    }

    #[test]
    fn json_round_trip_has_the_spec_keys() {
        let p = CyclictestParams::new(1000, Some(80), 2, Some(1));
        let r = from_output(&p, REAL);
        let dir = std::env::temp_dir().join(format!("tvc-cyclictest-json-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_json(&dir, &r).unwrap();
        let text = std::fs::read_to_string(dir.join("cyclictest.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        for key in [
            "available",
            "command",
            "period_us",
            "priority",
            "duration_s",
            "cpu",
            "latency_us",
            "histogram_us",
            "overflows",
            "error",
        ] {
            assert!(v.get(key).is_some(), "{key} missing");
        }
        assert_eq!(v["latency_us"]["p99"], 37);
        assert_eq!(v["histogram_us"][0], serde_json::json!([15, 2]));
        assert_eq!(serde_json::from_str::<CyclictestResult>(&text).unwrap(), r);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

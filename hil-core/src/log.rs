//! Off-thread logging. The loop pushes fixed-size, `Copy` records into a
//! lock-free single-producer ring (`rtrb`); a writer thread drains it to files.
//! A full ring drops the record and counts it: the loop never waits for the disk.
//!
//! Files written in the run directory:
//! - `signals.csv`: one row per cycle, the system's signals (names from the system);
//! - `tx_frames.jsonl`: every frame sent, with its signals decoded from the DBC;
//! - `timing.csv`: one row per cycle;
//! - `can.log`: every frame received and sent, in candump's log format
//!   (`(seconds.micros) iface ID#DATA`, `ID##<flags>DATA` for CAN FD), which
//!   can-utils' `canplayer` replays and python-can reads.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use can_protocol::{CanId, Database, Frame};

use crate::timing::CycleTiming;

/// Most signals one system can log per cycle (the bench's largest set: 44 with a vehicle, 55
/// with its IMU and altimeter modelled, 89 for the landing vehicle with four legs and four
/// RCS thrusters). A record is then about 1 KiB; the bench refuses a configuration with more
/// columns at build time (`bench::build::BuildError::TooManySignals`).
pub const MAX_SIGNALS: usize = 128;

/// One record for the writer. Fixed size on purpose (no boxing: the loop must not allocate).
#[derive(Clone, Copy, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum LogRecord {
    /// The system's signals at the end of a cycle.
    Signals {
        /// Cycle index.
        cycle: u64,
        /// Values, in the order of the signal names given at start; `len` used.
        values: [f64; MAX_SIGNALS],
        /// Number of values used.
        len: usize,
    },
    /// A frame the loop received.
    Rx {
        /// Cycle index.
        cycle: u64,
        /// The frame.
        frame: Frame,
        /// Receive time, CLOCK_REALTIME ns.
        timestamp_ns: i64,
    },
    /// A frame the loop sent.
    Tx {
        /// Cycle index.
        cycle: u64,
        /// The frame.
        frame: Frame,
        /// Send time, CLOCK_REALTIME ns.
        timestamp_ns: i64,
    },
    /// A cycle's timing.
    Timing(CycleTiming),
}

/// The loop's end of the log ring.
#[derive(Debug)]
pub struct LogProducer {
    ring: rtrb::Producer<LogRecord>,
    dropped: u64,
}

impl LogProducer {
    /// Push a record; when the ring is full the record is dropped and counted.
    pub fn push(&mut self, record: LogRecord) {
        if self.ring.push(record).is_err() {
            self.dropped += 1;
        }
    }
    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// What the writer needs to name things.
#[derive(Debug, Clone)]
pub struct LogLayout {
    /// Directory for the files (created if missing).
    pub dir: PathBuf,
    /// Names of the signal columns.
    pub signal_names: Vec<String>,
    /// DBC used to name and decode sent frames.
    pub database: Database,
    /// Loop period, to stamp rows with model time (end of cycle).
    pub period_s: f64,
    /// Interface name written in the CAN trace.
    pub interface: String,
}

/// A running writer thread.
#[derive(Debug)]
pub struct LogWriter {
    handle: JoinHandle<io::Result<u64>>,
}

impl LogWriter {
    /// Create the files and start the writer; `capacity` records fit in the ring.
    pub fn start(layout: LogLayout, capacity: usize) -> io::Result<(LogProducer, LogWriter)> {
        std::fs::create_dir_all(&layout.dir)?;
        let mut files = Files::create(&layout)?;
        let (producer, mut consumer) = rtrb::RingBuffer::new(capacity);
        let handle = std::thread::Builder::new().name("tvc-hil-log".into()).spawn(move || {
            let mut written = 0u64;
            loop {
                match consumer.pop() {
                    Ok(record) => {
                        files.write(&layout, &record)?;
                        written += 1;
                    }
                    Err(_) if consumer.is_abandoned() => break,
                    // Woken rarely: every wake-up of this thread is noise for the loop's core.
                    Err(_) => std::thread::sleep(Duration::from_millis(20)),
                }
            }
            files.flush()?;
            Ok(written)
        })?;
        Ok((LogProducer { ring: producer, dropped: 0 }, LogWriter { handle }))
    }

    /// Wait for the writer to drain the ring (the producer must be dropped first).
    /// Returns the number of records written.
    pub fn finish(self) -> io::Result<u64> {
        match self.handle.join() {
            Ok(result) => result,
            Err(_) => Err(io::Error::other("log writer thread panicked")),
        }
    }
}

struct Files {
    signals: BufWriter<File>,
    tx: BufWriter<File>,
    timing: BufWriter<File>,
    can: BufWriter<File>,
}

fn create(dir: &Path, name: &str) -> io::Result<BufWriter<File>> {
    let path = dir.join(name);
    File::create(&path)
        .map(BufWriter::new)
        .map_err(|e| io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display())))
}

impl Files {
    fn create(layout: &LogLayout) -> io::Result<Files> {
        let mut signals = create(&layout.dir, "signals.csv")?;
        write!(signals, "cycle,t_s")?;
        for name in &layout.signal_names {
            write!(signals, ",{name}")?;
        }
        writeln!(signals)?;
        let tx = create(&layout.dir, "tx_frames.jsonl")?;
        let mut timing = create(&layout.dir, "timing.csv")?;
        writeln!(timing, "cycle,wake_latency_ns,compute_ns,overrun")?;
        let can = create(&layout.dir, "can.log")?;
        Ok(Files { signals, tx, timing, can })
    }

    fn write(&mut self, layout: &LogLayout, record: &LogRecord) -> io::Result<()> {
        match record {
            LogRecord::Signals { cycle, values, len } => {
                write!(self.signals, "{cycle},{}", end_of_cycle_s(*cycle, layout.period_s))?;
                for v in &values[..(*len).min(MAX_SIGNALS)] {
                    write!(self.signals, ",{v}")?;
                }
                writeln!(self.signals)
            }
            LogRecord::Rx { frame, timestamp_ns, .. } => {
                writeln!(self.can, "{}", candump_line(*timestamp_ns, &layout.interface, frame))
            }
            LogRecord::Tx { cycle, frame, timestamp_ns } => {
                writeln!(self.can, "{}", candump_line(*timestamp_ns, &layout.interface, frame))?;
                let line = tx_frame_json(&layout.database, *cycle, end_of_cycle_s(*cycle, layout.period_s), frame);
                writeln!(self.tx, "{line}")
            }
            LogRecord::Timing(t) => {
                let wake = t.wake_latency_ns.map(|w| w.to_string()).unwrap_or_default();
                writeln!(self.timing, "{},{wake},{},{}", t.cycle, t.compute_ns, u8::from(t.overrun))
            }
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        self.signals.flush()?;
        self.tx.flush()?;
        self.can.flush()?;
        self.timing.flush()
    }
}

/// Model time at the end of `cycle`.
fn end_of_cycle_s(cycle: u64, period_s: f64) -> f64 {
    (cycle + 1) as f64 * period_s
}

/// One line of a candump log (`candump -L`): `(1700000000.123456) vcan0 123#11223344`;
/// extended IDs take 8 hex digits, CAN FD frames `##` and a flags digit (1: bit-rate switch).
pub fn candump_line(timestamp_ns: i64, interface: &str, frame: &Frame) -> String {
    use std::fmt::Write as _;
    let seconds = timestamp_ns.div_euclid(1_000_000_000);
    let micros = timestamp_ns.rem_euclid(1_000_000_000) / 1000;
    let mut line = format!("({seconds}.{micros:06}) {interface} ");
    match frame.id() {
        CanId::Standard(id) => write!(line, "{id:03X}"),
        CanId::Extended(id) => write!(line, "{id:08X}"),
    }
    .expect("writing to a String");
    line.push_str(match (frame.is_fd(), frame.is_brs()) {
        (true, true) => "##1",
        (true, false) => "##0",
        (false, _) => "#",
    });
    for b in frame.data() {
        write!(line, "{b:02X}").expect("writing to a String");
    }
    line
}

/// One `tx_frames.jsonl` line: the frame, its message name and decoded signals.
pub fn tx_frame_json(database: &Database, cycle: u64, t_s: f64, frame: &Frame) -> String {
    let mut signals = serde_json::Map::new();
    let mut name = serde_json::Value::Null;
    if let Some(message) = database.index_of_id(frame.id()).map(|i| &database.messages[i]) {
        name = message.name.clone().into();
        for signal in &message.signals {
            let value = signal.decode(frame.data());
            signals.insert(signal.name.clone(), serde_json::json!(value));
        }
    }
    let data: String = frame.data().iter().map(|b| format!("{b:02x}")).collect();
    serde_json::json!({
        "cycle": cycle,
        "t_s": t_s,
        "id": frame.id().raw(),
        "extended": matches!(frame.id(), CanId::Extended(_)),
        "name": name,
        "data": data,
        "signals": signals,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record holds MAX_SIGNALS values and little else: the ring (65536 records in
    /// `tvc-hil run`) stays near 70 MiB.
    #[test]
    fn a_log_record_is_its_signals_and_a_few_words() {
        let size = std::mem::size_of::<LogRecord>();
        assert!((8 * MAX_SIGNALS..=8 * MAX_SIGNALS + 64).contains(&size), "{size} bytes");
    }
    use can_protocol::TVC_BENCH_DBC;

    #[test]
    fn the_writer_turns_records_into_the_three_files() {
        let dir = std::env::temp_dir().join(format!("hil-core-log-{}", std::process::id()));
        let database = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let state = database.message("TVC_STATE").unwrap().clone();
        let mut frame = state.new_frame();
        state.signal("Pitch").unwrap().encode(frame.data_mut(), 1.234);
        let layout = LogLayout {
            dir: dir.clone(),
            signal_names: vec!["a".into(), "b".into()],
            database,
            period_s: 0.001,
            interface: "vcan0".into(),
        };
        let (mut producer, writer) = LogWriter::start(layout, 16).unwrap();
        let mut values = [0.0; MAX_SIGNALS];
        values[0] = 1.5;
        values[1] = -2.0;
        producer.push(LogRecord::Signals { cycle: 0, values, len: 2 });
        producer.push(LogRecord::Tx { cycle: 0, frame, timestamp_ns: 1_700_000_000_123_456_789 });
        let sync = Frame::new(CanId::Standard(0x80), &[5]).unwrap();
        producer.push(LogRecord::Rx { cycle: 0, frame: sync, timestamp_ns: 1_700_000_000_000_001_000 });
        producer.push(LogRecord::Timing(CycleTiming {
            cycle: 0,
            wake_latency_ns: Some(42),
            compute_ns: 7,
            overrun: false,
        }));
        drop(producer);
        assert_eq!(writer.finish().unwrap(), 4);
        let signals = std::fs::read_to_string(dir.join("signals.csv")).unwrap();
        assert_eq!(signals, "cycle,t_s,a,b\n0,0.001,1.5,-2\n");
        let timing = std::fs::read_to_string(dir.join("timing.csv")).unwrap();
        assert_eq!(timing, "cycle,wake_latency_ns,compute_ns,overrun\n0,42,7,0\n");
        let tx: serde_json::Value =
            serde_json::from_str(std::fs::read_to_string(dir.join("tx_frames.jsonl")).unwrap().trim()).unwrap();
        assert_eq!(tx["name"], "TVC_STATE");
        assert_eq!(tx["id"], 0x180);
        assert!((tx["signals"]["Pitch"].as_f64().unwrap() - 1.234).abs() < 1e-9);
        let can = std::fs::read_to_string(dir.join("can.log")).unwrap();
        let lines: Vec<&str> = can.lines().collect();
        assert_eq!(lines.len(), 2, "{can}");
        assert!(lines[0].starts_with("(1700000000.123456) vcan0 180#"), "{}", lines[0]);
        assert_eq!(lines[1], "(1700000000.000001) vcan0 080#05");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The candump format as can-utils' lib.c writes it (`sprint_canframe`): 3 hex digits
    /// for standard IDs, 8 for extended, uppercase data; `##` and a flags nibble for CAN FD.
    #[test]
    fn candump_lines_follow_can_utils() {
        let ext = Frame::new(CanId::Extended(0x18DA_F110), &[0xde, 0xad]).unwrap();
        assert_eq!(candump_line(5_000_000, "can0", &ext), "(0.005000) can0 18DAF110#DEAD");
        let fd = Frame::new(CanId::Standard(0x123), &[0u8; 12]).unwrap();
        assert_eq!(candump_line(2_500_000_000, "vcan0", &fd), format!("(2.500000) vcan0 123##0{}", "00".repeat(12)));
        let brs = Frame::new(CanId::Standard(0x123), &[0xAB; 8]).unwrap().with_fd(true, true);
        assert_eq!(candump_line(2_500_000_000, "vcan0", &brs), format!("(2.500000) vcan0 123##1{}", "AB".repeat(8)));
        let empty = Frame::new(CanId::Standard(0x7ff), &[]).unwrap();
        assert_eq!(candump_line(1_000_000_000, "vcan0", &empty), "(1.000000) vcan0 7FF#");
    }
}

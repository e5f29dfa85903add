//! The hardware boundary: a [`Bus`] moves CAN frames; backends are SocketCAN
//! ([`SocketCanBus`]) and an in-process pair ([`LoopbackBus`]).
//!
//! Every call is non-blocking except [`Bus::wait_readable`], which only the
//! stepped clock uses. A full transmit queue is an error the caller counts, never
//! a wait.

mod loopback;
mod socketcan_bus;

use std::time::Duration;

use can_protocol::Frame;
use thiserror::Error;

pub use loopback::LoopbackBus;
pub use socketcan_bus::SocketCanBus;

/// A received frame with the time it arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RxFrame {
    /// The frame.
    pub frame: Frame,
    /// Arrival time, nanoseconds of CLOCK_REALTIME (the kernel's receive timestamp
    /// on SocketCAN, the send time on the loopback bus); `None` when unavailable.
    pub timestamp_ns: Option<i64>,
}

/// Why a bus operation failed.
#[derive(Debug, Error)]
pub enum BusError {
    /// The named interface does not exist.
    #[error(
        "CAN interface '{iface}' not found. Create a virtual one with \
         `sudo vcan-setup/vcan-up.sh {iface}`, or bring up a real one with \
         `sudo vcan-setup/can-up.sh {iface} 1000000` (see vcan-setup/README.md); \
         or run without CAN: `--bus loopback`"
    )]
    InterfaceNotFound {
        /// Interface name.
        iface: String,
    },
    /// This kernel cannot open CAN sockets at all.
    #[error(
        "this kernel has no SocketCAN support (cannot open a CAN socket for '{iface}'). \
         Run inside a VM with a CAN-capable kernel: `vcan-setup/with-vcan.sh -- <command>` \
         (see vcan-setup/README.md), or run without CAN: `--bus loopback`"
    )]
    NoCanSupport {
        /// Interface name.
        iface: String,
    },
    /// The transmit queue is full (ENOBUFS / EAGAIN); the frame was not sent.
    #[error("transmit queue full")]
    TxQueueFull,
    /// The interface is down (ENETDOWN at run time: reported once each time the link goes
    /// down; the same socket works again once it is up).
    #[error("interface is down")]
    InterfaceDown,
    /// The interface the socket was bound to is gone (ENODEV / ENXIO at run time: deleted, e.g.
    /// a USB adapter unplugged or its driver reloaded). The socket never works again; the
    /// SocketCAN backend opens a new one once an interface of that name exists
    /// ([`Bus::swap_in_reopened`]).
    #[error("interface is gone (deleted)")]
    InterfaceGone,
    /// A frame the backend cannot carry (e.g. CAN FD on a classic socket).
    #[error("frame not supported by this bus: {0}")]
    Unsupported(&'static str),
    /// Any other I/O error.
    #[error("bus I/O error: {0}")]
    Io(#[from] std::io::Error),
}

/// A CAN bus as the loop sees it.
pub trait Bus {
    /// The next received frame, if one is waiting. Never blocks.
    fn try_recv(&mut self) -> Result<Option<RxFrame>, BusError>;
    /// Queue a frame for sending. Never blocks.
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;
    /// Wait until a frame may be readable or `timeout` passed; true when readable.
    fn wait_readable(&mut self, timeout: Duration) -> Result<bool, BusError>;
    /// Frames the backend received but could not pass on (remote, error or
    /// malformed frames), counted since start.
    fn discarded(&self) -> u64 {
        0
    }
    /// True when the bus can carry CAN FD frames (a SocketCAN interface with MTU 72; the
    /// in-process loopback always can).
    fn fd_capable(&self) -> bool {
        true
    }
    /// True when the other side can never send again (in-process peer gone).
    fn is_closed(&self) -> bool {
        false
    }
    /// Frames the kernel dropped before the loop could read them (the socket's receive queue
    /// was full), since the socket opened. Read once, after the run (it costs a syscall).
    fn kernel_rx_drops(&self) -> u64 {
        0
    }
    /// Error frames the controller reported (SocketCAN error class frames), and how many of
    /// them said bus-off, since start.
    fn error_frames(&self) -> ErrorFrameCounts {
        ErrorFrameCounts::default()
    }
    /// The loop's swap point after [`BusError::InterfaceGone`]: when the backend has a new
    /// socket ready on the re-created interface, use it from now on and return true. The
    /// loop calls it once per cycle (and while the stepped clock waits for SYNC), so it must
    /// cost no more than an atomic load while nothing is waiting, and never allocate or block.
    fn swap_in_reopened(&mut self) -> bool {
        false
    }
}

/// What the CAN controller reported through error frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ErrorFrameCounts {
    /// Error frames of any class.
    pub error_frames: u64,
    /// Of those, the ones that report bus-off (`CAN_ERR_BUSOFF`).
    pub bus_off: u64,
    /// Of those, the ones that report a controller restart after bus-off (`CAN_ERR_RESTARTED`).
    pub restarted: u64,
}

/// Frames queued by the system in its write phase; fixed capacity, no allocation per cycle.
#[derive(Debug)]
pub struct TxQueue {
    frames: Vec<Frame>,
    overflowed: u64,
}

impl TxQueue {
    /// A queue that holds at most `capacity` frames per cycle.
    pub fn with_capacity(capacity: usize) -> Self {
        TxQueue { frames: Vec::with_capacity(capacity), overflowed: 0 }
    }
    /// Queue a frame; beyond capacity it is dropped and counted.
    pub fn push(&mut self, frame: Frame) {
        if self.frames.len() < self.frames.capacity() {
            self.frames.push(frame);
        } else {
            self.overflowed += 1;
        }
    }
    /// Frames queued this cycle.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }
    /// Frames queued this cycle, to alter in place (fault injection on the sender's side).
    pub fn frames_mut(&mut self) -> &mut [Frame] {
        &mut self.frames
    }
    /// Keep only the frames for which `keep` is true (order kept, no allocation).
    pub fn retain(&mut self, keep: impl FnMut(&Frame) -> bool) {
        self.frames.retain(keep);
    }
    /// Empty the queue (keeps its capacity).
    pub fn clear(&mut self) {
        self.frames.clear();
    }
    /// Frames dropped because the queue was full, since start.
    pub fn overflowed(&self) -> u64 {
        self.overflowed
    }
}

/// CLOCK_REALTIME now, in nanoseconds (the clock of kernel receive timestamps).
pub fn realtime_now_ns() -> i64 {
    crate::clock::clock_ns(libc::CLOCK_REALTIME)
}

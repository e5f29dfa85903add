//! SocketCAN backend: a non-blocking raw CAN socket (the `socketcan` crate) with
//! the kernel's receive timestamps (SO_TIMESTAMPNS). The socket is opened in CAN FD mode
//! (CAN_RAW_FD_FRAMES), so it carries classic and FD frames alike; whether the interface
//! itself can carry FD frames is its MTU (72 for CAN FD, 16 for classic CAN).
//!
//! # An interface that is deleted and comes back
//! A USB adapter unplugged and plugged back, or a driver module reloaded, deletes the
//! interface and creates a new one of the same name. The kernel unbinds every raw socket of
//! the old one (ENODEV once on receive, ENXIO on every send, nothing received again), so the
//! socket is useless from then on; an interface only taken down and up again (ENETDOWN)
//! keeps its socket, which goes on working once the link is up.
//!
//! Recovery, without the loop's thread opening anything: when the loop meets ENODEV or ENXIO
//! it marks the reopen slot *wanted* (one compare-and-swap). A watcher thread, started with
//! the bus, looks at the slot every [`REOPEN_POLL`] and, while it is wanted and an interface
//! of that name is up, opens a socket on it with the options of [`SocketCanBus::open`] (and
//! reads its MTU again); that socket goes into the slot. The loop takes it at its swap point
//! ([`Bus::swap_in_reopened`]: one atomic load per cycle while nothing is waiting) and hands
//! the old socket back through a second slot for the watcher to close (closing a raw CAN
//! socket takes the kernel's rtnl lock, which `ip link` holds: the loop must not wait on it).
//! The new socket is bound, so frames sent to it from the moment it opened are kept until
//! the loop reads them.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, IntoRawFd, OwnedFd, RawFd};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, UNIX_EPOCH};

use can_protocol::{CanId, Frame};
use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, EmbeddedFrame, ExtendedId, Id, Socket, SocketOptions,
    StandardId,
};

use super::{Bus, BusError, ErrorFrameCounts, RxFrame};

/// `CAN_ERR_BUSOFF` and `CAN_ERR_RESTARTED` of linux/can/error.h.
const CAN_ERR_BUSOFF: u32 = 0x0000_0040;
const CAN_ERR_RESTARTED: u32 = 0x0000_0100;

/// MTU of a CAN FD interface (`struct canfd_frame`); a classic one has 16.
const CANFD_MTU: u32 = 72;

/// How often the watcher thread looks whether the loop lost its interface and, while it has,
/// tries to open a socket on an interface of the same name.
pub const REOPEN_POLL: Duration = Duration::from_millis(100);

/// A raw CAN socket (FD mode) bound to one interface, reopened when the interface is deleted
/// and re-created (see the module's documentation).
#[derive(Debug)]
pub struct SocketCanBus {
    socket: CanFdSocket,
    /// The interface can carry CAN FD frames (its MTU is 72).
    fd_capable: bool,
    discarded: u64,
    errors: ErrorFrameCounts,
    /// What the loop and the watcher thread share.
    link: Arc<Link>,
    watcher: Option<JoinHandle<()>>,
    /// Kernel receive-queue drops of the sockets replaced so far.
    retired_drops: u64,
}

/// The lock-free meeting point of the loop and the watcher thread.
#[derive(Debug)]
struct Link {
    /// Loop → watcher: wanted (the interface is gone); watcher → loop: the new socket.
    reopen: FdSlot,
    /// Whether the interface of the socket in `reopen` carries CAN FD (written before it).
    reopen_fd_capable: AtomicBool,
    /// Loop → watcher: a replaced socket, to close.
    retired: FdSlot,
    /// The bus is being dropped: the watcher ends.
    stop: AtomicBool,
}

/// One file descriptor handed from one thread to another without a lock. The slot is empty,
/// *wanted* (a thread asks another for a descriptor), or holds a descriptor it owns until one
/// is taken (dropping the slot closes it).
#[derive(Debug)]
struct FdSlot(AtomicI32);

impl FdSlot {
    const EMPTY: RawFd = -1;
    const WANTED: RawFd = -2;

    fn new() -> Self {
        FdSlot(AtomicI32::new(Self::EMPTY))
    }

    /// Mark an empty slot wanted (no effect when it is wanted already or holds a descriptor).
    fn want(&self) {
        if self.0.load(Ordering::Relaxed) == Self::EMPTY {
            let _ = self.0.compare_exchange(Self::EMPTY, Self::WANTED, Ordering::Relaxed, Ordering::Relaxed);
        }
    }

    fn is_wanted(&self) -> bool {
        self.0.load(Ordering::Acquire) == Self::WANTED
    }

    fn is_empty(&self) -> bool {
        self.0.load(Ordering::Acquire) == Self::EMPTY
    }

    /// One relaxed load: whether a descriptor waits to be taken.
    fn holds_fd(&self) -> bool {
        self.0.load(Ordering::Relaxed) >= 0
    }

    /// Put `fd` into the slot if it is in state `from`; gives `fd` back otherwise.
    fn put_if(&self, from: RawFd, fd: OwnedFd) -> Result<(), OwnedFd> {
        let raw = fd.into_raw_fd();
        match self.0.compare_exchange(from, raw, Ordering::Release, Ordering::Relaxed) {
            Ok(_) => Ok(()),
            // SAFETY: `raw` came from `into_raw_fd` just above and was not stored anywhere.
            Err(_) => Err(unsafe { OwnedFd::from_raw_fd(raw) }),
        }
    }

    /// Put `fd` into an empty slot.
    fn put(&self, fd: OwnedFd) -> Result<(), OwnedFd> {
        self.put_if(Self::EMPTY, fd)
    }

    /// Answer a wanted slot with `fd`.
    fn fulfil(&self, fd: OwnedFd) -> Result<(), OwnedFd> {
        self.put_if(Self::WANTED, fd)
    }

    /// The descriptor in the slot, if any (the slot becomes empty).
    fn take(&self) -> Option<OwnedFd> {
        let raw = self.0.load(Ordering::Acquire);
        if raw < 0 {
            return None;
        }
        self.0.compare_exchange(raw, Self::EMPTY, Ordering::Acquire, Ordering::Relaxed).ok().map(|raw| {
            // SAFETY: a non-negative value in the slot is a descriptor the slot owns (`put_if`);
            // the successful exchange moved that ownership here, and only here.
            unsafe { OwnedFd::from_raw_fd(raw) }
        })
    }
}

impl Drop for FdSlot {
    fn drop(&mut self) {
        drop(self.take());
    }
}

impl SocketCanBus {
    /// Open `iface` (e.g. `vcan0`, `can0`) non-blocking, with receive timestamps, and start
    /// the watcher thread that reopens it if the interface is deleted and re-created.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        Self::open_with_notice(iface, |_| {})
    }

    /// As [`SocketCanBus::open`]; `on_reopen` is called on the watcher thread (never the
    /// loop's) each time a socket has been opened on a re-created interface, with the number
    /// of such reopenings so far. Frames sent to the interface from then on reach the loop.
    pub fn open_with_notice(iface: &str, on_reopen: impl FnMut(u64) + Send + 'static) -> Result<Self, BusError> {
        ensure_kernel_has_can(iface)?;
        let socket = CanFdSocket::open(iface).map_err(|e| open_error(iface, e))?;
        configure(&socket)?;
        let fd_capable = interface_fd_capable(iface);
        let link = Arc::new(Link {
            reopen: FdSlot::new(),
            reopen_fd_capable: AtomicBool::new(false),
            retired: FdSlot::new(),
            stop: AtomicBool::new(false),
        });
        let watcher = {
            let (iface, link) = (iface.to_string(), Arc::clone(&link));
            std::thread::Builder::new()
                .name("tvc-hil-can-watch".into())
                .spawn(move || watch(&iface, &link, on_reopen))?
        };
        Ok(SocketCanBus {
            socket,
            fd_capable,
            discarded: 0,
            errors: ErrorFrameCounts::default(),
            link,
            watcher: Some(watcher),
            retired_drops: 0,
        })
    }

    /// A run-time error of the socket as a [`BusError`]; an interface found gone asks the
    /// watcher for a new socket.
    fn runtime_error(&self, err: io::Error) -> BusError {
        let error = io_to_bus_error(err);
        if matches!(error, BusError::InterfaceGone) {
            self.link.reopen.want();
        }
        error
    }
}

impl Drop for SocketCanBus {
    fn drop(&mut self) {
        self.link.stop.store(true, Ordering::Release);
        if let Some(watcher) = self.watcher.take() {
            watcher.thread().unpark();
            let _ = watcher.join();
        }
        // Sockets still in the slots are closed with `link`.
    }
}

/// The socket options of every socket the bus uses, the first and any reopened one.
fn configure(socket: &CanFdSocket) -> io::Result<()> {
    socket.set_nonblocking(true)?;
    socket.set_recv_timestamp(true)?;
    // The controller's error frames (bus-off, error passive, restarts) are counted.
    socket.set_error_filter_accept_all()
}

/// The watcher thread: closes the sockets the loop replaced, and while the loop wants a new
/// socket tries every [`REOPEN_POLL`] to open one on `iface`.
fn watch(iface: &str, link: &Link, mut on_reopen: impl FnMut(u64)) {
    let mut reopened = 0u64;
    while !link.stop.load(Ordering::Acquire) {
        // Before a new socket is offered, so the loop always finds the retired slot empty.
        drop(link.retired.take());
        // Only once the new interface is up: its MTU (CAN FD or not) is set by then, and a
        // socket bound to a down interface would only report ENETDOWN.
        if link.reopen.is_wanted() && interface_is_up(iface) {
            let opened = CanFdSocket::open(iface).and_then(|socket| configure(&socket).map(|()| socket));
            if let Ok(socket) = opened {
                link.reopen_fd_capable.store(interface_fd_capable(iface), Ordering::Relaxed);
                if link.reopen.fulfil(into_owned_fd(socket)).is_ok() {
                    reopened += 1;
                    on_reopen(reopened);
                }
            }
        }
        std::thread::park_timeout(REOPEN_POLL);
    }
}

fn into_owned_fd(socket: CanFdSocket) -> OwnedFd {
    // SAFETY: `into_raw_fd` gives up the socket's open descriptor; nothing else owns it.
    unsafe { OwnedFd::from_raw_fd(socket.into_raw_fd()) }
}

/// The interface's MTU as sysfs reports it (None when it cannot be read).
fn interface_mtu(iface: &str) -> Option<u32> {
    let path = std::path::Path::new("/sys/class/net").join(iface).join("mtu");
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// The interface exists and is up (IFF_UP in sysfs's `flags`).
fn interface_is_up(iface: &str) -> bool {
    let path = std::path::Path::new("/sys/class/net").join(iface).join("flags");
    std::fs::read_to_string(path).is_ok_and(|flags| flags_say_up(&flags))
}

/// sysfs's `flags` of an interface ("0x81\n") has IFF_UP.
fn flags_say_up(flags: &str) -> bool {
    let hex = flags.trim().trim_start_matches("0x");
    u32::from_str_radix(hex, 16).is_ok_and(|flags| flags & libc::IFF_UP as u32 != 0)
}

fn interface_fd_capable(iface: &str) -> bool {
    interface_mtu(iface).is_some_and(|mtu| mtu >= CANFD_MTU)
}

/// A CAN socket that cannot even be created means the kernel has no AF_CAN.
fn ensure_kernel_has_can(iface: &str) -> Result<(), BusError> {
    // SAFETY: plain socket(2) call; the descriptor is closed right away.
    let fd = unsafe { libc::socket(libc::AF_CAN, libc::SOCK_RAW, libc::CAN_RAW) };
    if fd < 0 {
        let err = io::Error::last_os_error();
        return match err.raw_os_error() {
            Some(libc::EAFNOSUPPORT) | Some(libc::EPROTONOSUPPORT) => {
                Err(BusError::NoCanSupport { iface: iface.to_string() })
            }
            _ => Err(BusError::Io(err)),
        };
    }
    // SAFETY: fd is a descriptor we own.
    unsafe { libc::close(fd) };
    Ok(())
}

fn open_error(iface: &str, err: io::Error) -> BusError {
    match err.raw_os_error() {
        Some(libc::ENODEV) | Some(libc::ENXIO) => BusError::InterfaceNotFound { iface: iface.to_string() },
        _ if err.kind() == io::ErrorKind::NotFound => BusError::InterfaceNotFound { iface: iface.to_string() },
        Some(libc::EAFNOSUPPORT) => BusError::NoCanSupport { iface: iface.to_string() },
        _ => BusError::Io(err),
    }
}

/// What an error of a bound socket means at run time. ENODEV (the kernel unbound the socket:
/// its interface was deleted) and ENXIO (a send on a socket whose interface index no longer
/// exists) say the interface is gone; ENETDOWN that it is down (reported once per socket each
/// time the link goes down; the socket works again once it is up).
fn io_to_bus_error(err: io::Error) -> BusError {
    match err.raw_os_error() {
        Some(libc::ENOBUFS) | Some(libc::EAGAIN) => BusError::TxQueueFull,
        Some(libc::ENETDOWN) => BusError::InterfaceDown,
        Some(libc::ENXIO) | Some(libc::ENODEV) => BusError::InterfaceGone,
        _ => BusError::Io(err),
    }
}

/// The socket's kernel drop counter: frames refused because its receive queue was full.
fn socket_rx_drops(fd: RawFd) -> u64 {
    // SO_MEMINFO (asm-generic/socket.h) fills `sk_meminfo`; its SK_MEMINFO_DROPS entry is
    // the socket's drop counter.
    const SO_MEMINFO: libc::c_int = 55;
    let mut info = [0u32; 9];
    let mut len = std::mem::size_of_val(&info) as libc::socklen_t;
    // SAFETY: `info` is a valid buffer of `len` bytes for the call's duration.
    let rc = unsafe { libc::getsockopt(fd, libc::SOL_SOCKET, SO_MEMINFO, info.as_mut_ptr().cast(), &mut len) };
    let drops = libc::SK_MEMINFO_DROPS as usize;
    if rc == 0 && (len as usize) > drops * 4 {
        u64::from(info[drops])
    } else {
        0
    }
}

fn to_socketcan_id(id: CanId) -> Option<Id> {
    match id {
        CanId::Standard(raw) => StandardId::new(raw).map(Id::Standard),
        CanId::Extended(raw) => ExtendedId::new(raw).map(Id::Extended),
    }
}

fn from_socketcan_id(id: Id) -> CanId {
    match id {
        Id::Standard(s) => CanId::Standard(s.as_raw()),
        Id::Extended(e) => CanId::Extended(e.as_raw()),
    }
}

impl Bus for SocketCanBus {
    fn try_recv(&mut self) -> Result<Option<RxFrame>, BusError> {
        loop {
            let (frame, time) = match self.socket.read_frame_with_timestamp() {
                Ok(received) => received,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.runtime_error(e)),
            };
            let received = match frame {
                CanAnyFrame::Normal(data) => Frame::new(from_socketcan_id(data.id()), data.data()),
                CanAnyFrame::Fd(fd) => Frame::new(from_socketcan_id(fd.id()), fd.data())
                    .map(|frame| frame.with_fd(true, fd.flags().contains(FdFlags::BRS))),
                // Remote frames carry no signals: count them, read on.
                CanAnyFrame::Remote(_) => {
                    self.discarded += 1;
                    continue;
                }
                // The controller's reports: count them by class, read on.
                CanAnyFrame::Error(e) => {
                    self.errors.error_frames += 1;
                    self.errors.bus_off += u64::from(e.error_bits() & CAN_ERR_BUSOFF != 0);
                    self.errors.restarted += u64::from(e.error_bits() & CAN_ERR_RESTARTED != 0);
                    continue;
                }
            };
            let timestamp_ns = time.duration_since(UNIX_EPOCH).ok().and_then(|d| i64::try_from(d.as_nanos()).ok());
            match received {
                Ok(frame) => return Ok(Some(RxFrame { frame, timestamp_ns })),
                Err(_) => {
                    self.discarded += 1;
                    continue;
                }
            }
        }
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let id = to_socketcan_id(frame.id()).ok_or(BusError::Unsupported("identifier out of range"))?;
        if frame.is_fd() {
            if !self.fd_capable {
                return Err(BusError::Unsupported("CAN FD frame on a classic CAN interface (MTU 16)"));
            }
            let flags = if frame.is_brs() { FdFlags::BRS } else { FdFlags::empty() };
            let fd_frame = CanFdFrame::with_flags(id, frame.data(), flags)
                .ok_or(BusError::Unsupported("payload not a CAN FD length"))?;
            return self.socket.write_frame(&fd_frame).map_err(|e| self.runtime_error(e));
        }
        let can_frame =
            CanDataFrame::new(id, frame.data()).ok_or(BusError::Unsupported("payload longer than 8 bytes"))?;
        self.socket.write_frame(&can_frame).map_err(|e| self.runtime_error(e))
    }

    fn fd_capable(&self) -> bool {
        self.fd_capable
    }

    fn wait_readable(&mut self, timeout: Duration) -> Result<bool, BusError> {
        let mut pfd = libc::pollfd { fd: self.socket.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        let timeout_ms = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX);
        // SAFETY: one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut pfd, 1, timeout_ms) };
        if n < 0 {
            let err = io::Error::last_os_error();
            if err.kind() == io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(self.runtime_error(err));
        }
        // The pending error itself (ENETDOWN, ENODEV) is read, and classified, by `try_recv`.
        if pfd.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0 && n > 0 {
            return Err(BusError::InterfaceDown);
        }
        Ok(n > 0)
    }

    fn discarded(&self) -> u64 {
        self.discarded
    }

    fn error_frames(&self) -> ErrorFrameCounts {
        self.errors
    }

    fn kernel_rx_drops(&self) -> u64 {
        self.retired_drops + socket_rx_drops(self.socket.as_raw_fd())
    }

    /// The swap point. Nothing here allocates or waits: one relaxed load while no socket is
    /// offered; on a swap (once per re-created interface) an exchange on each slot and one
    /// getsockopt (the old socket's drop counter, which dies with it). The old socket is
    /// closed by the watcher.
    fn swap_in_reopened(&mut self) -> bool {
        // The watcher empties `retired` before it offers a socket, so it is empty here; were
        // it not, the swap waits for the next call rather than close a socket on this thread.
        if !self.link.reopen.holds_fd() || !self.link.retired.is_empty() {
            return false;
        }
        let Some(fd) = self.link.reopen.take() else { return false };
        self.retired_drops += socket_rx_drops(self.socket.as_raw_fd());
        let old = std::mem::replace(&mut self.socket, CanFdSocket::from(fd));
        self.fd_capable = self.link.reopen_fd_capable.load(Ordering::Relaxed);
        if let Err(old) = self.link.retired.put(into_owned_fd(old)) {
            drop(old); // unreachable (only this thread fills `retired`, checked empty above)
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;

    /// One end of a connected socket pair as an `OwnedFd`, and the other end to check it with.
    fn pair() -> (OwnedFd, UnixStream) {
        let (a, b) = UnixStream::pair().unwrap();
        (OwnedFd::from(a), b)
    }

    fn classify(errno: i32) -> BusError {
        io_to_bus_error(io::Error::from_raw_os_error(errno))
    }

    #[test]
    fn run_time_errors_say_whether_the_interface_is_down_or_gone() {
        assert!(matches!(classify(libc::ENETDOWN), BusError::InterfaceDown));
        assert!(matches!(classify(libc::ENODEV), BusError::InterfaceGone));
        assert!(matches!(classify(libc::ENXIO), BusError::InterfaceGone));
        assert!(matches!(classify(libc::ENOBUFS), BusError::TxQueueFull));
        assert!(matches!(classify(libc::EAGAIN), BusError::TxQueueFull));
        assert!(matches!(classify(libc::EIO), BusError::Io(_)));
        // At open, a missing interface is a clear error, not a run-time "gone".
        assert!(matches!(
            open_error("vcan9", io::Error::from_raw_os_error(libc::ENODEV)),
            BusError::InterfaceNotFound { .. }
        ));
    }

    #[test]
    fn an_interface_is_reopened_only_once_it_is_up() {
        assert!(flags_say_up("0x81\n")); // a vcan that is up: IFF_UP | IFF_NOARP
        assert!(!flags_say_up("0x80\n")); // the same, down
        assert!(flags_say_up("0x1003"));
        assert!(!flags_say_up("garbage"));
        assert!(!interface_is_up("tvc-hil-none0"));
    }

    #[test]
    fn the_reopen_slot_goes_empty_wanted_full_empty() {
        let slot = FdSlot::new();
        assert!(slot.is_empty() && !slot.is_wanted() && !slot.holds_fd());
        // Nobody asked: a descriptor is not accepted as an answer.
        let (fd, _peer) = pair();
        let fd = slot.fulfil(fd).unwrap_err();
        slot.want();
        slot.want();
        assert!(slot.is_wanted() && !slot.holds_fd() && slot.take().is_none());
        slot.fulfil(fd).unwrap();
        assert!(slot.holds_fd() && !slot.is_wanted());
        // Full: neither a second answer nor a new want changes it.
        let (other, _other_peer) = pair();
        assert!(slot.fulfil(other).is_err());
        slot.want();
        assert!(slot.holds_fd());
        assert!(slot.take().is_some());
        assert!(slot.is_empty() && slot.take().is_none());
    }

    #[test]
    fn a_descriptor_crosses_threads_intact_and_a_dropped_slot_closes_what_it_holds() {
        let slot = Arc::new(FdSlot::new());
        slot.want();
        let (fd, mut peer) = pair();
        let producer = {
            let slot = Arc::clone(&slot);
            std::thread::spawn(move || slot.fulfil(fd).is_ok())
        };
        assert!(producer.join().unwrap());
        let mut taken = std::fs::File::from(slot.take().unwrap());
        taken.write_all(b"sync").unwrap();
        let mut got = [0u8; 4];
        peer.read_exact(&mut got).unwrap();
        assert_eq!(&got, b"sync");

        let retired = FdSlot::new();
        let (fd, mut peer) = pair();
        retired.put(fd).unwrap();
        drop(retired);
        assert_eq!(peer.read(&mut got).unwrap(), 0, "the slot's descriptor was not closed");
    }

    /// The watcher closes a replaced socket, keeps trying while the interface does not exist
    /// (no socket is offered), and ends promptly when the bus goes.
    #[test]
    fn the_watcher_closes_retired_sockets_and_stops_on_request() {
        let link = Arc::new(Link {
            reopen: FdSlot::new(),
            reopen_fd_capable: AtomicBool::new(false),
            retired: FdSlot::new(),
            stop: AtomicBool::new(false),
        });
        let (fd, mut peer) = pair();
        link.retired.put(fd).unwrap();
        link.reopen.want();
        let watcher = {
            let link = Arc::clone(&link);
            std::thread::spawn(move || watch("tvc-hil-none0", &link, |_| panic!("no such interface")))
        };
        peer.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let mut got = [0u8; 1];
        assert_eq!(peer.read(&mut got).expect("the retired socket was not closed"), 0);
        std::thread::sleep(REOPEN_POLL * 2);
        assert!(link.reopen.is_wanted());
        link.stop.store(true, Ordering::Release);
        watcher.thread().unpark();
        watcher.join().expect("the watcher offered a socket on an interface that does not exist");
    }
}

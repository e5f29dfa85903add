//! SocketCAN backend: a non-blocking raw CAN socket (the `socketcan` crate) with
//! the kernel's receive timestamps (SO_TIMESTAMPNS). The socket is opened in CAN FD mode
//! (CAN_RAW_FD_FRAMES), so it carries classic and FD frames alike; whether the interface
//! itself can carry FD frames is its MTU (72 for CAN FD, 16 for classic CAN).

use std::io;
use std::os::fd::AsRawFd;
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

/// A raw CAN socket (FD mode) bound to one interface.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: CanFdSocket,
    /// The interface can carry CAN FD frames (its MTU is 72).
    fd_capable: bool,
    discarded: u64,
    errors: ErrorFrameCounts,
}

impl SocketCanBus {
    /// Open `iface` (e.g. `vcan0`, `can0`) non-blocking, with receive timestamps.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        ensure_kernel_has_can(iface)?;
        let socket = CanFdSocket::open(iface).map_err(|e| open_error(iface, e))?;
        socket.set_nonblocking(true)?;
        socket.set_recv_timestamp(true)?;
        // The controller's error frames (bus-off, error passive, restarts) are counted.
        socket.set_error_filter_accept_all()?;
        let fd_capable = interface_mtu(iface).is_some_and(|mtu| mtu >= CANFD_MTU);
        Ok(SocketCanBus { socket, fd_capable, discarded: 0, errors: ErrorFrameCounts::default() })
    }
}

/// The interface's MTU as sysfs reports it (None when it cannot be read).
fn interface_mtu(iface: &str) -> Option<u32> {
    let path = std::path::Path::new("/sys/class/net").join(iface).join("mtu");
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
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

fn io_to_bus_error(err: io::Error) -> BusError {
    match err.raw_os_error() {
        Some(libc::ENOBUFS) | Some(libc::EAGAIN) => BusError::TxQueueFull,
        Some(libc::ENETDOWN) | Some(libc::ENXIO) | Some(libc::ENODEV) => BusError::InterfaceDown,
        _ => BusError::Io(err),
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
                Err(e) => return Err(io_to_bus_error(e)),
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
            return self.socket.write_frame(&fd_frame).map_err(io_to_bus_error);
        }
        let can_frame =
            CanDataFrame::new(id, frame.data()).ok_or(BusError::Unsupported("payload longer than 8 bytes"))?;
        self.socket.write_frame(&can_frame).map_err(io_to_bus_error)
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
            return Err(io_to_bus_error(err));
        }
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
        // SO_MEMINFO (asm-generic/socket.h) fills `sk_meminfo`; its SK_MEMINFO_DROPS entry is
        // the socket's drop counter (frames refused because the receive queue was full).
        const SO_MEMINFO: libc::c_int = 55;
        let mut info = [0u32; 9];
        let mut len = std::mem::size_of_val(&info) as libc::socklen_t;
        // SAFETY: `info` is a valid buffer of `len` bytes for the call's duration.
        let rc = unsafe {
            libc::getsockopt(self.socket.as_raw_fd(), libc::SOL_SOCKET, SO_MEMINFO, info.as_mut_ptr().cast(), &mut len)
        };
        let drops = libc::SK_MEMINFO_DROPS as usize;
        if rc == 0 && (len as usize) > drops * 4 {
            u64::from(info[drops])
        } else {
            0
        }
    }
}

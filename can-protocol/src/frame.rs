//! A CAN frame as plain data: identifier, length and up to 64 data bytes
//! (room for CAN FD), `Copy` so that it moves through lock-free queues.

use thiserror::Error;

/// Largest payload of any frame (CAN FD); classic frames use at most 8.
pub const MAX_DATA_LEN: usize = 64;

/// A CAN identifier: 11-bit standard or 29-bit extended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CanId {
    /// 11-bit identifier (0..=0x7FF).
    Standard(u16),
    /// 29-bit identifier (0..=0x1FFF_FFFF).
    Extended(u32),
}

impl CanId {
    /// The numeric identifier without any flag bit.
    pub fn raw(self) -> u32 {
        match self {
            CanId::Standard(id) => u32::from(id),
            CanId::Extended(id) => id,
        }
    }
}

/// Why a frame could not be built.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum FrameError {
    /// The payload is longer than the frame type allows.
    #[error("payload of {0} bytes is longer than {MAX_DATA_LEN}")]
    TooLong(usize),
    /// A CAN FD payload length that is not one of 0..=8, 12, 16, 20, 24, 32, 48, 64.
    #[error("{0} bytes is not a valid CAN FD length")]
    InvalidFdLength(usize),
    /// The identifier does not fit its format.
    #[error("identifier {0:#x} out of range for its format")]
    IdOutOfRange(u32),
}

/// Largest 11-bit identifier.
const MAX_STANDARD_ID: u16 = 0x7FF;
/// Largest 29-bit identifier.
const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;
/// Payload lengths above 8 that a CAN FD DLC can express.
const FD_LENGTHS: [usize; 7] = [12, 16, 20, 24, 32, 48, 64];

/// Ok when the identifier fits its format.
pub(crate) fn check_id(id: CanId) -> Result<(), FrameError> {
    let fits = match id {
        CanId::Standard(raw) => raw <= MAX_STANDARD_ID,
        CanId::Extended(raw) => raw <= MAX_EXTENDED_ID,
    };
    if fits {
        Ok(())
    } else {
        Err(FrameError::IdOutOfRange(id.raw()))
    }
}

/// Ok when a frame can carry exactly `len` payload bytes (a DLC exists for it).
pub(crate) fn check_len(len: usize) -> Result<(), FrameError> {
    if len <= 8 || FD_LENGTHS.contains(&len) {
        Ok(())
    } else if len > MAX_DATA_LEN {
        Err(FrameError::TooLong(len))
    } else {
        Err(FrameError::InvalidFdLength(len))
    }
}

/// One CAN frame. `len` bytes of `data` are meaningful; the rest are zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    id: CanId,
    len: u8,
    /// CAN FD format (any frame over 8 bytes is, and a short one may be).
    fd: bool,
    /// CAN FD bit-rate switch.
    brs: bool,
    data: [u8; MAX_DATA_LEN],
}

impl Frame {
    /// A frame with the given identifier and payload (0..=8 bytes classic, or a valid FD length).
    pub fn new(id: CanId, payload: &[u8]) -> Result<Frame, FrameError> {
        let mut frame = Frame::zeroed(id, payload.len())?;
        frame.data_mut().copy_from_slice(payload);
        Ok(frame)
    }
    /// A frame of `len` zero bytes, to be filled by [`crate::MessageDef::encode`].
    pub fn zeroed(id: CanId, len: usize) -> Result<Frame, FrameError> {
        check_id(id)?;
        check_len(len)?;
        Ok(Frame {
            id,
            // check_len guarantees len <= 64.
            len: len as u8,
            fd: len > 8,
            brs: false,
            data: [0; MAX_DATA_LEN],
        })
    }
    /// The identifier.
    pub fn id(&self) -> CanId {
        self.id
    }
    /// Payload length in bytes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }
    /// True when the payload is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The payload.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len()]
    }
    /// The payload, writable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        let len = self.len();
        &mut self.data[..len]
    }
    /// True for a CAN FD frame: set with [`with_fd`](Self::with_fd), and always when the
    /// payload is longer than 8 bytes.
    pub fn is_fd(&self) -> bool {
        self.fd || self.len > 8
    }
    /// True for a CAN FD frame sent with bit-rate switching.
    pub fn is_brs(&self) -> bool {
        self.is_fd() && self.brs
    }
    /// The same frame as a CAN FD frame (`fd`; a payload over 8 bytes stays FD anyway), with
    /// or without bit-rate switching.
    pub fn with_fd(mut self, fd: bool, brs: bool) -> Frame {
        self.fd = fd || self.len > 8;
        self.brs = self.fd && brs;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A short frame may be FD (and switch bit rate); a long one always is; a classic frame
    /// never switches bit rate.
    #[test]
    fn fd_and_bit_rate_switch_flags() {
        let id = CanId::Extended(0x18FF_1010);
        let short = Frame::zeroed(id, 8).unwrap();
        assert!(!short.is_fd() && !short.is_brs());
        assert!(!short.with_fd(false, true).is_brs(), "BRS needs FD");
        let fd = short.with_fd(true, true);
        assert!(fd.is_fd() && fd.is_brs());
        assert!(fd.with_fd(true, false).is_fd() && !fd.with_fd(true, false).is_brs());
        let long = Frame::zeroed(id, 64).unwrap();
        assert!(long.is_fd() && !long.is_brs());
        assert!(long.with_fd(false, false).is_fd(), "64 bytes stay FD");
        assert_ne!(short, fd, "the format is part of the frame");
    }

    #[test]
    fn classic_and_fd_lengths() {
        let id = CanId::Standard(0x123);
        for len in (0..=8).chain(FD_LENGTHS) {
            let payload: Vec<u8> = (0..len as u8).collect();
            let frame = Frame::new(id, &payload).expect("valid length");
            assert_eq!(frame.len(), len);
            assert_eq!(frame.data(), &payload[..]);
            assert_eq!(frame.is_empty(), len == 0);
            assert_eq!(frame.is_fd(), len > 8);
        }
        for len in [9, 10, 11, 13, 15, 17, 25, 33, 47, 49, 63] {
            assert_eq!(Frame::zeroed(id, len), Err(FrameError::InvalidFdLength(len)));
        }
        assert_eq!(Frame::zeroed(id, 65), Err(FrameError::TooLong(65)));
        assert_eq!(Frame::new(id, &[0; 100]), Err(FrameError::TooLong(100)));
    }

    #[test]
    fn identifier_ranges() {
        assert!(Frame::zeroed(CanId::Standard(0x7FF), 8).is_ok());
        assert_eq!(Frame::zeroed(CanId::Standard(0x800), 8), Err(FrameError::IdOutOfRange(0x800)));
        assert!(Frame::zeroed(CanId::Extended(0x1FFF_FFFF), 8).is_ok());
        assert_eq!(Frame::zeroed(CanId::Extended(0x2000_0000), 8), Err(FrameError::IdOutOfRange(0x2000_0000)));
        assert_eq!(CanId::Extended(0x18FF_1234).raw(), 0x18FF_1234);
        assert_eq!(CanId::Standard(0x100).raw(), 0x100);
    }

    #[test]
    fn zeroed_is_zero_and_writable() {
        let mut frame = Frame::zeroed(CanId::Extended(1), 64).expect("valid");
        assert!(frame.data().iter().all(|&b| b == 0));
        frame.data_mut()[63] = 0xAA;
        assert_eq!(frame.data()[63], 0xAA);
        assert_eq!(frame.id(), CanId::Extended(1));
    }
}

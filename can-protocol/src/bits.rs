//! Where a signal's bits live in a payload, with the DBC start-bit conventions.
//!
//! Intel (`@1`): the start bit is the signal's least significant bit, and the
//! signal occupies payload bits `start .. start + size`, where payload bit `i` is
//! bit `i % 8` of byte `i / 8`.
//!
//! Motorola (`@0`): the start bit is the signal's most significant bit in the same
//! "sawtooth" numbering; from there the signal runs towards lower bits of the same
//! byte and continues at bit 7 of the next byte (Vector / cantools semantics).
//! That is easiest to handle in a *linear big-endian* numbering, where linear bit
//! `l` is bit `7 - l % 8` of byte `l / 8`: the signal then occupies linear bits
//! `msb .. msb + size` with the most significant bit first.
//!
//! Both directions work a byte at a time, never allocate, and treat bytes beyond
//! the end of `data` as absent (reads give 0, writes are dropped), so a short
//! frame can never cause a panic.

use crate::ByteOrder;

/// Number of payload bits needed to hold a signal, i.e. one past its last bit in
/// the numbering that runs in the signal's direction (Intel: DBC numbering;
/// Motorola: linear big-endian numbering). The signal fits in `len` bytes iff the
/// result is `<= 8 * len`. Computed in u64 so that any parsed start bit and size
/// can be checked before they are narrowed.
pub(crate) fn end_bit(order: ByteOrder, start_bit: u64, size: u64) -> u64 {
    match order {
        ByteOrder::Intel => start_bit.saturating_add(size),
        ByteOrder::Motorola => motorola_msb_linear(start_bit).saturating_add(size),
    }
}

/// The linear big-endian index of the DBC (sawtooth) bit `start_bit`.
fn motorola_msb_linear(start_bit: u64) -> u64 {
    (start_bit / 8) * 8 + (7 - start_bit % 8)
}

/// `n` low bits set, for `n <= 8`.
fn low_mask(n: u32) -> u8 {
    // n <= 8, so the value is at most 0xFF.
    ((1u16 << n) - 1) as u8
}

/// Read the `size` (1..=64) bits of a signal, zero-extended.
pub(crate) fn extract(data: &[u8], order: ByteOrder, start_bit: u16, size: u8) -> u64 {
    let size = u32::from(size.min(64));
    match order {
        ByteOrder::Intel => extract_intel(data, usize::from(start_bit), size),
        ByteOrder::Motorola => {
            let msb = motorola_msb_linear(u64::from(start_bit));
            // start_bit is a u16, so msb < 2^16 + 8 fits in usize.
            extract_motorola(data, msb as usize, size)
        }
    }
}

/// Write the low `size` (1..=64) bits of `raw`, leaving all other bits untouched.
pub(crate) fn insert(data: &mut [u8], order: ByteOrder, start_bit: u16, size: u8, raw: u64) {
    let size = u32::from(size.min(64));
    match order {
        ByteOrder::Intel => insert_intel(data, usize::from(start_bit), size, raw),
        ByteOrder::Motorola => {
            let msb = motorola_msb_linear(u64::from(start_bit));
            insert_motorola(data, msb as usize, size, raw)
        }
    }
}

fn extract_intel(data: &[u8], mut pos: usize, size: u32) -> u64 {
    let mut raw = 0u64;
    let mut done = 0u32; // bits collected so far, from the LSB up
    while done < size {
        let bit = (pos % 8) as u32;
        let n = (8 - bit).min(size - done);
        let byte = data.get(pos / 8).copied().unwrap_or(0);
        raw |= u64::from((byte >> bit) & low_mask(n)) << done;
        done += n;
        pos += n as usize;
    }
    raw
}

fn insert_intel(data: &mut [u8], mut pos: usize, size: u32, raw: u64) {
    let mut done = 0u32;
    while done < size {
        let bit = (pos % 8) as u32;
        let n = (8 - bit).min(size - done);
        let mask = low_mask(n) << bit;
        // Truncation intended: the chunk is the next (at most 8) bits of `raw`.
        let chunk = ((raw >> done) as u8) << bit;
        if let Some(byte) = data.get_mut(pos / 8) {
            *byte = (*byte & !mask) | (chunk & mask);
        }
        done += n;
        pos += n as usize;
    }
}

fn extract_motorola(data: &[u8], mut lin: usize, size: u32) -> u64 {
    let mut raw = 0u64;
    let mut done = 0u32; // bits collected so far, from the MSB down
    while done < size {
        let off = (lin % 8) as u32; // distance from the byte's bit 7
        let n = (8 - off).min(size - done);
        let byte = data.get(lin / 8).copied().unwrap_or(0);
        let chunk = (byte >> (8 - off - n)) & low_mask(n);
        // n < 64, and bits shifted out are zero because done + n <= 64.
        raw = (raw << n) | u64::from(chunk);
        done += n;
        lin += n as usize;
    }
    raw
}

fn insert_motorola(data: &mut [u8], mut lin: usize, size: u32, raw: u64) {
    let mut done = 0u32;
    while done < size {
        let off = (lin % 8) as u32;
        let n = (8 - off).min(size - done);
        let shift = 8 - off - n; // position of the chunk's lowest bit in the byte
        let mask = low_mask(n) << shift;
        // The chunk is raw bits [size - done - n, size - done); truncation intended.
        let chunk = ((raw >> (size - done - n)) as u8 & low_mask(n)) << shift;
        if let Some(byte) = data.get_mut(lin / 8) {
            *byte = (*byte & !mask) | chunk;
        }
        done += n;
        lin += n as usize;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference placement, one bit at a time by walking the DBC numbering as the
    /// DBC specification describes it (independent of the byte-wise code above).
    /// Returns the DBC bit index of each raw bit, LSB first.
    pub(crate) fn reference_positions(order: ByteOrder, start: u16, size: u8) -> Vec<usize> {
        let mut positions = Vec::new();
        match order {
            ByteOrder::Intel => {
                for k in 0..usize::from(size) {
                    positions.push(usize::from(start) + k);
                }
            }
            ByteOrder::Motorola => {
                // Walk from the MSB: down within a byte, then to bit 7 of the next byte.
                let mut p = usize::from(start);
                for _ in 0..size {
                    positions.push(p);
                    p = if p % 8 == 0 { p + 15 } else { p - 1 };
                }
                positions.reverse(); // LSB first
            }
        }
        positions
    }

    fn reference_extract(data: &[u8], order: ByteOrder, start: u16, size: u8) -> u64 {
        reference_positions(order, start, size)
            .iter()
            .enumerate()
            .map(|(k, &p)| u64::from((data[p / 8] >> (p % 8)) & 1) << k)
            .sum()
    }

    #[test]
    fn intel_examples() {
        // 12 bits from bit 4: low nibble of the value in the high nibble of byte 0.
        let mut d = [0u8; 8];
        insert(&mut d, ByteOrder::Intel, 4, 12, 0xABC);
        assert_eq!(d[..2], [0xC0, 0xAB]);
        assert_eq!(extract(&d, ByteOrder::Intel, 4, 12), 0xABC);
    }

    #[test]
    fn motorola_examples() {
        // 16 bits with MSB at bit 7 of byte 0: plain big-endian u16 in bytes 0..2.
        let mut d = [0u8; 8];
        insert(&mut d, ByteOrder::Motorola, 7, 16, 0x1234);
        assert_eq!(d[..3], [0x12, 0x34, 0x00]);
        // 12 bits with MSB at bit 3 of byte 0: low nibble of byte 0, then byte 1.
        let mut d = [0u8; 8];
        insert(&mut d, ByteOrder::Motorola, 3, 12, 0xABC);
        assert_eq!(d[..2], [0x0A, 0xBC]);
        assert_eq!(extract(&d, ByteOrder::Motorola, 3, 12), 0xABC);
    }

    #[test]
    fn full_64_bits_both_orders() {
        let v = 0x0123_4567_89AB_CDEF;
        let mut d = [0u8; 8];
        insert(&mut d, ByteOrder::Intel, 0, 64, v);
        assert_eq!(d, v.to_le_bytes());
        assert_eq!(extract(&d, ByteOrder::Intel, 0, 64), v);
        insert(&mut d, ByteOrder::Motorola, 7, 64, v);
        assert_eq!(d, v.to_be_bytes());
        assert_eq!(extract(&d, ByteOrder::Motorola, 7, 64), v);
    }

    #[test]
    fn matches_reference_walk_exhaustively_on_16_bytes() {
        let data: Vec<u8> = (0..16u8).map(|i| i.wrapping_mul(0x9D) ^ 0x3C).collect();
        for order in [ByteOrder::Intel, ByteOrder::Motorola] {
            for start in 0..128u16 {
                for size in 1..=64u8 {
                    if end_bit(order, start.into(), size.into()) > 128 {
                        continue;
                    }
                    assert_eq!(
                        extract(&data, order, start, size),
                        reference_extract(&data, order, start, size),
                        "{order:?} start {start} size {size}"
                    );
                }
            }
        }
    }

    #[test]
    fn end_bit_matches_reference_walk() {
        for start in 0..128u16 {
            for size in 1..=64u8 {
                let lin_end = reference_positions(ByteOrder::Motorola, start, size)
                    .iter()
                    .map(|&p| (p / 8) * 8 + 7 - p % 8)
                    .max()
                    .map(|m| m as u64 + 1);
                assert_eq!(Some(end_bit(ByteOrder::Motorola, start.into(), size.into())), lin_end);
            }
        }
    }

    #[test]
    fn short_data_reads_zero_and_drops_writes() {
        let mut d = [0xFFu8; 2];
        assert_eq!(extract(&d, ByteOrder::Intel, 8, 16), 0xFF);
        assert_eq!(extract(&d, ByteOrder::Motorola, 15, 16), 0xFF00);
        insert(&mut d, ByteOrder::Intel, 12, 16, 0);
        assert_eq!(d, [0xFF, 0x0F]);
        insert(&mut d, ByteOrder::Motorola, 7, 64, 0);
        assert_eq!(d, [0, 0]);
        insert(&mut [], ByteOrder::Intel, 500, 64, u64::MAX);
    }
}

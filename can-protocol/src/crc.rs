//! 8-bit CRCs, table-driven, with any generator polynomial, initial value and final XOR
//! (not reflected): the family the AUTOSAR E2E profiles use. [`Crc8::SAE_J1850`] is the
//! reference protocol's (check value 0x4B over the ASCII string "123456789");
//! [`Crc8::AUTOSAR_P1`] is the same polynomial as E2E profile 1 applies it (start value and
//! final XOR 0x00); [`Crc8::H2F`] is CRC-8/AUTOSAR (polynomial 0x2F).

/// The parameters of an 8-bit CRC (MSB first, no reflection).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crc8Params {
    /// Generator polynomial, top bit implicit (0x1D is x^8 + x^4 + x^3 + x^2 + 1).
    pub polynomial: u8,
    /// Initial register value.
    pub init: u8,
    /// Value XORed into the register at the end.
    pub xor_out: u8,
}

/// An 8-bit CRC with its byte-at-a-time lookup table, built once (at compile time for the
/// constants) so that the per-frame CRC is one table look-up per byte on the real-time thread.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Crc8 {
    params: Crc8Params,
    table: [u8; 256],
}

impl std::fmt::Debug for Crc8 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.params.fmt(f)
    }
}

impl Crc8 {
    /// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF.
    pub const SAE_J1850: Crc8 = Crc8::new(Crc8Params { polynomial: 0x1D, init: 0xFF, xor_out: 0xFF });
    /// The J1850 polynomial as AUTOSAR E2E profile 1 uses it: initial value and final XOR 0x00.
    pub const AUTOSAR_P1: Crc8 = Crc8::new(Crc8Params { polynomial: 0x1D, init: 0x00, xor_out: 0x00 });
    /// CRC-8/AUTOSAR ("8H2F", E2E profile 2): polynomial 0x2F, initial value and final XOR 0xFF.
    pub const H2F: Crc8 = Crc8::new(Crc8Params { polynomial: 0x2F, init: 0xFF, xor_out: 0xFF });

    /// The CRC with these parameters.
    pub const fn new(params: Crc8Params) -> Crc8 {
        let mut table = [0u8; 256];
        let mut byte = 0;
        while byte < 256 {
            // `byte < 256`, so the cast is lossless.
            let mut reg = byte as u8;
            let mut bit = 0;
            while bit < 8 {
                reg = if reg & 0x80 != 0 { (reg << 1) ^ params.polynomial } else { reg << 1 };
                bit += 1;
            }
            table[byte] = reg;
            byte += 1;
        }
        Crc8 { params, table }
    }
    /// Its parameters.
    pub fn params(&self) -> Crc8Params {
        self.params
    }
    /// A fresh computation.
    pub fn start(&self) -> Crc8State<'_> {
        Crc8State { crc: self, state: self.params.init }
    }
    /// The CRC of one byte slice.
    pub fn checksum(&self, bytes: &[u8]) -> u8 {
        let mut state = self.start();
        state.update(bytes);
        state.finish()
    }
}

/// An incremental computation over several byte slices.
#[derive(Clone, Copy, Debug)]
pub struct Crc8State<'c> {
    crc: &'c Crc8,
    state: u8,
}

impl Crc8State<'_> {
    /// Feed bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.state = self.crc.table[usize::from(self.state ^ b)];
        }
    }
    /// The CRC (the register XOR the final value).
    pub fn finish(&self) -> u8 {
        self.state ^ self.crc.params.xor_out
    }
}

/// CRC-8 SAE J1850 of one byte slice.
pub fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    Crc8::SAE_J1850.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straightforward bit-serial definition, to check the table against.
    fn bitwise(p: Crc8Params, bytes: &[u8]) -> u8 {
        let mut reg = p.init;
        for &b in bytes {
            reg ^= b;
            for _ in 0..8 {
                reg = if reg & 0x80 != 0 { (reg << 1) ^ p.polynomial } else { reg << 1 };
            }
        }
        reg ^ p.xor_out
    }

    #[test]
    fn published_check_value() {
        // The catalogue check value of CRC-8/SAE-J1850.
        assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
    }

    #[test]
    fn independent_vectors() {
        // Expected values computed with Python `crccheck` 1.3.1
        // (`crccheck.crc.Crc8SaeJ1850.calc(data)`), see tests/data/gen_crc_vectors.py.
        for (data, crc) in CRCCHECK_VECTORS {
            assert_eq!(crc8_sae_j1850(data), *crc, "data {data:02x?}");
        }
    }

    #[test]
    fn incremental_equals_one_shot() {
        let data = b"The quick brown fox jumps over the lazy dog";
        for split in 0..=data.len() {
            let (a, b) = data.split_at(split);
            let mut crc = Crc8::SAE_J1850.start();
            crc.update(a);
            crc.update(&[]);
            crc.update(b);
            assert_eq!(crc.finish(), crc8_sae_j1850(data));
        }
    }

    #[test]
    fn table_matches_bitwise_definition() {
        let mut data = Vec::new();
        for crc in [
            Crc8::SAE_J1850,
            Crc8::AUTOSAR_P1,
            Crc8::H2F,
            Crc8::new(Crc8Params { polynomial: 0x07, init: 0x5A, xor_out: 0x33 }),
        ] {
            data.clear();
            for i in 0..=255u8 {
                data.push(i.wrapping_mul(37) ^ 0x5A);
                assert_eq!(crc.checksum(&data), bitwise(crc.params(), &data), "{crc:?}");
                assert_eq!(crc.checksum(&[i]), bitwise(crc.params(), &[i]), "{crc:?}");
            }
        }
    }

    #[test]
    fn catalogue_check_values() {
        // The CRC catalogue's CRC-8/AUTOSAR check value is 0xDF; the J1850 polynomial with
        // zero initial value and final XOR gives 0x37 (crccheck 1.3.1: `Crc8Base` with poly
        // 0x1D, init 0, xor 0, no reflection).
        assert_eq!(Crc8::H2F.checksum(b"123456789"), 0xDF);
        assert_eq!(Crc8::AUTOSAR_P1.checksum(b"123456789"), 0x37);
    }

    // @generated by tests/data/gen_crc_vectors.py (crccheck 1.3.1)
    const CRCCHECK_VECTORS: &[(&[u8], u8)] = &[
        (&[], 0x00),
        (&[0x00], 0x3B),
        (&[0xFF], 0xFF),
        (&[0x31, 0x32, 0x33, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39], 0x4B),
        (&[0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07], 0xA7),
        (&[0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00], 0xE9),
        (&[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF], 0xC1),
        (&[0xF2, 0x01, 0x83], 0x37),
        (
            &[
                0x00, 0x03, 0x06, 0x09, 0x0C, 0x0F, 0x12, 0x15, 0x18, 0x1B, 0x1E, 0x21, 0x24, 0x27, 0x2A, 0x2D, 0x30,
                0x33, 0x36, 0x39, 0x3C, 0x3F, 0x42, 0x45, 0x48, 0x4B, 0x4E, 0x51, 0x54, 0x57, 0x5A, 0x5D, 0x60, 0x63,
                0x66, 0x69, 0x6C, 0x6F, 0x72, 0x75, 0x78, 0x7B, 0x7E, 0x81, 0x84, 0x87, 0x8A, 0x8D, 0x90, 0x93, 0x96,
                0x99, 0x9C, 0x9F, 0xA2, 0xA5, 0xA8, 0xAB, 0xAE, 0xB1, 0xB4, 0xB7, 0xBA, 0xBD, 0xC0, 0xC3, 0xC6, 0xC9,
                0xCC, 0xCF, 0xD2, 0xD5, 0xD8, 0xDB, 0xDE, 0xE1, 0xE4, 0xE7, 0xEA, 0xED, 0xF0, 0xF3, 0xF6, 0xF9, 0xFC,
                0xFF,
            ],
            0xCE,
        ),
    ];
}

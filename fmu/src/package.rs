//! The `.fmu` archive: a ZIP of `modelDescription.xml` and `binaries/<platform>/<id>.so`,
//! written here (stored entries, no compression: FMI allows it, and it keeps the packager
//! free of a ZIP dependency).

use std::io::{self, Write};
use std::path::Path;

use crate::description::model_description;
use crate::variables::Variant;

/// The FMI 3.0 platform tuple of this build (`<arch>-<os>`), e.g. `x86_64-linux`.
pub fn platform() -> String {
    let os = match std::env::consts::OS {
        "macos" => "darwin",
        other => other,
    };
    format!("{}-{os}", std::env::consts::ARCH)
}

/// The shared library's file extension on this platform.
pub fn library_extension() -> &'static str {
    match std::env::consts::OS {
        "windows" => "dll",
        "macos" => "dylib",
        _ => "so",
    }
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as ZIP wants it.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &byte in data {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A ZIP archive of `files` (name, contents), stored, in order.
pub fn zip(files: &[(String, Vec<u8>)]) -> io::Result<Vec<u8>> {
    let too_big = || io::Error::other("a file of the archive exceeds 4 GiB (no ZIP64 here)");
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in files {
        let offset = u32::try_from(out.len()).map_err(|_| too_big())?;
        let size = u32::try_from(data.len()).map_err(|_| too_big())?;
        let crc = crc32(data);
        let name_len = u16::try_from(name.len()).map_err(|_| too_big())?;
        // Local file header: version 2.0, no flags, stored, DOS time 1980-01-01 00:00.
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        for v in [20u16, 0, 0, 0, 0x21] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in [crc, size, size] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&name_len.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        // Its central directory entry (made by Unix, version 2.0; mode 0644 in the
        // external attributes).
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        for v in [0x0314u16, 20, 0, 0, 0, 0x21] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        for v in [crc, size, size] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        for v in [name_len, 0, 0, 0, 0] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        central.extend_from_slice(&(0o100644u32 << 16).to_le_bytes());
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let count = u16::try_from(files.len()).map_err(|_| too_big())?;
    let central_offset = u32::try_from(out.len()).map_err(|_| too_big())?;
    let central_size = u32::try_from(central.len()).map_err(|_| too_big())?;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    for v in [0u16, 0, count, count] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&central_size.to_le_bytes());
    out.extend_from_slice(&central_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    Ok(out)
}

/// Write `<out>/<model identifier>.fmu` of `variant` with `library` (this crate's cdylib)
/// as its binary; returns the path.
pub fn write_fmu(variant: Variant, library: &Path, out: &Path) -> Result<std::path::PathBuf, String> {
    let lib = stripped(library)?;
    let id = variant.model_identifier();
    let files = vec![
        ("modelDescription.xml".to_string(), model_description(variant)?.into_bytes()),
        (format!("binaries/{}/{id}.{}", platform(), library_extension()), lib),
    ];
    let bytes = zip(&files).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let path = out.join(format!("{id}.fmu"));
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(&bytes))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

/// The library without its debug information (the release profile keeps some for the
/// profilers: ~70 MB) when binutils' `strip` is on PATH, else as it is.
fn stripped(library: &Path) -> Result<Vec<u8>, String> {
    let tmp = std::env::temp_dir().join(format!("tvc-fmu-{}.so", std::process::id()));
    let status = std::process::Command::new("strip").arg("--strip-debug").arg("-o").arg(&tmp).arg(library).status();
    let bytes = match status {
        Ok(s) if s.success() => std::fs::read(&tmp),
        _ => std::fs::read(library),
    };
    let _ = std::fs::remove_file(&tmp);
    bytes.map_err(|e| format!("cannot read the FMU library {}: {e}", library.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The check value of CRC-32/ISO-HDLC (the ZIP CRC) is 0xCBF43926 for "123456789".
    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }
}

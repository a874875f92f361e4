//! The whole-file checksums of a closed recording: the data section's CRC-32 (in its data-end
//! record) and the summary's (in the footer). MCAP lets a writer leave either at 0, "not
//! computed"; this project's recordings compute both, and every attachment's own.

use crate::reader::{ReadError, Recording};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// The checksums a recording holds, each checked against its bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Checksums {
    pub data_section: u32,
    pub summary: u32,
}

/// The CRC-32 of `len` bytes of `file` from `start`.
fn crc_of(file: &mut BufReader<File>, start: u64, len: u64) -> std::io::Result<u32> {
    file.seek(SeekFrom::Start(start))?;
    let mut hasher = crc32fast::Hasher::new();
    let mut left = len;
    let mut buf = vec![0u8; 1 << 16];
    while left > 0 {
        let n = (left as usize).min(buf.len());
        file.read_exact(&mut buf[..n])?;
        hasher.update(&buf[..n]);
        left -= n as u64;
    }
    Ok(hasher.finalize())
}

fn u32_at(file: &mut BufReader<File>, at: u64) -> std::io::Result<u32> {
    let mut b = [0u8; 4];
    file.seek(SeekFrom::Start(at))?;
    file.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

/// Checks the data-section and summary CRCs of the recording at `path` and returns them; a
/// stored 0 or a mismatch is an error that names the section.
pub fn check_checksums(path: &Path) -> Result<Checksums, ReadError> {
    let recording = Recording::open(path)?;
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = BufReader::new(File::open(path).map_err(io)?);
    let len = file.get_ref().metadata().map_err(io)?.len();
    // Data-end record: opcode, length (8), CRC (4), right before the summary. Footer: opcode,
    // length, summary start, summary offset start, CRC, then the closing magic (8).
    let data_end = recording.summary_start.saturating_sub(13);
    let footer_crc_at = len.saturating_sub(8 + 4);
    let checks = [
        ("data section", 0, data_end, data_end + 9),
        (
            "summary",
            recording.summary_start,
            footer_crc_at - recording.summary_start,
            footer_crc_at,
        ),
    ];
    let mut found = [0u32; 2];
    for (k, (what, start, length, stored_at)) in checks.into_iter().enumerate() {
        let stored = u32_at(&mut file, stored_at).map_err(io)?;
        let computed = crc_of(&mut file, start, length).map_err(io)?;
        if stored == 0 || stored != computed {
            return Err(ReadError::Corrupt {
                path: path.to_path_buf(),
                offset: stored_at,
                what: format!(
                    "the {what} CRC is {stored:08x}, its bytes give {computed:08x}{}",
                    if stored == 0 { " (not computed)" } else { "" }
                ),
            });
        }
        found[k] = stored;
    }
    Ok(Checksums {
        data_section: found[0],
        summary: found[1],
    })
}

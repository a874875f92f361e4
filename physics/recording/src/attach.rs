//! Adding a file to a closed recording. `report.json` exists only once the orchestrator has
//! collected the run, after physics closed `recording.mcap`, and MCAP has no append. Re-encoding
//! the whole file would cost as much as recording it again, so the data section is copied byte
//! for byte, the attachment goes after it, and the summary is rewritten with the attachment's
//! index (group offsets, the footer and every CRC recomputed: the data section's, the
//! attachment's and the summary's). The copy replaces the original atomically: the file on disk
//! is always a whole recording, with or without the report.

use crate::reader::{ReadError, Recording};
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

const OP_FOOTER: u8 = 0x02;
const OP_ATTACHMENT: u8 = 0x09;
const OP_ATTACHMENT_INDEX: u8 = 0x0A;
const OP_STATISTICS: u8 = 0x0B;
const OP_SUMMARY_OFFSET: u8 = 0x0E;
const OP_DATA_END: u8 = 0x0F;
const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// `attachment_count` in a Statistics record's body.
const STATISTICS_ATTACHMENT_COUNT: std::ops::Range<usize> = 14..18;

#[derive(Debug, thiserror::Error)]
pub enum AttachError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{}: {what}", path.display())]
    Layout { path: PathBuf, what: String },
    #[error("{} already has an attachment {name:?}", path.display())]
    Exists { path: PathBuf, name: String },
    #[error("cannot write {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A writer that keeps the CRC-32 of what went through it since the last `take_crc`.
struct Crc32Writer<W> {
    inner: W,
    hasher: crc32fast::Hasher,
}

impl<W: Write> Write for Crc32Writer<W> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(bytes)?;
        self.hasher.update(&bytes[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W> Crc32Writer<W> {
    fn new(inner: W) -> Self {
        Crc32Writer {
            inner,
            hasher: crc32fast::Hasher::new(),
        }
    }

    /// The CRC of the bytes since the last call, and a fresh start.
    fn take_crc(&mut self) -> u32 {
        std::mem::take(&mut self.hasher).finalize()
    }
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

fn record(out: &mut impl Write, opcode: u8, body: &[u8]) -> std::io::Result<u64> {
    out.write_all(&[opcode])?;
    out.write_all(&(body.len() as u64).to_le_bytes())?;
    out.write_all(body)?;
    Ok(9 + body.len() as u64)
}

/// Splits a summary section into its records, raw.
fn records(bytes: &[u8]) -> Option<Vec<(u8, &[u8])>> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let opcode = *bytes.get(at)?;
        let len = u64::from_le_bytes(bytes.get(at + 1..at + 9)?.try_into().ok()?) as usize;
        out.push((opcode, bytes.get(at + 9..at + 9 + len)?));
        at += 9 + len;
    }
    Some(out)
}

/// Adds `data` as attachment `name` to the recording at `path`. On failure the recording is
/// left as it was.
pub fn attach(path: &Path, name: &str, media_type: &str, data: &[u8]) -> Result<(), AttachError> {
    let tmp = path.with_extension("mcap.tmp");
    let done = copy_with_attachment(path, &tmp, name, media_type, data).and_then(|()| {
        std::fs::rename(&tmp, path).map_err(|source| AttachError::Io {
            path: path.to_path_buf(),
            source,
        })
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// `what` is not where the layout puts it in the recording at `path`.
fn layout_error(path: &Path) -> impl Fn(&str) -> AttachError + Copy + '_ {
    move |what| AttachError::Layout {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

/// Reading or writing the file at `path` failed.
fn io_error(path: &Path) -> impl Fn(std::io::Error) -> AttachError + Copy + '_ {
    move |source| AttachError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Where the data section's DataEnd record starts, and the summary section's bytes, checked to
/// be laid out as the writer lays them.
fn data_end_and_summary(
    path: &Path,
    recording: &Recording,
) -> Result<(File, u64, Vec<u8>), AttachError> {
    let (layout, read_io) = (layout_error(path), io_error(path));
    let mut file = File::open(path).map_err(read_io)?;
    // The data section ends with a DataEnd record (opcode, length 4, CRC) right before the
    // summary.
    let data_end_at = recording
        .summary_start
        .checked_sub(13)
        .ok_or_else(|| layout("no data-end record before the summary"))?;
    let mut data_end = [0u8; 9];
    file.seek(SeekFrom::Start(data_end_at)).map_err(read_io)?;
    file.read_exact(&mut data_end).map_err(read_io)?;
    if data_end[0] != OP_DATA_END
        || u64::from_le_bytes(data_end[1..9].try_into().unwrap_or_default()) != 4
    {
        return Err(layout(
            "the record before the summary is not the data-end record",
        ));
    }
    // The reader checked that the summary offsets, when present, follow the summary.
    if recording.summary_offset_start == 0 {
        return Err(layout("the footer has no summary offsets"));
    }
    let summary_len = recording.summary_offset_start - recording.summary_start;
    let mut summary = vec![0u8; summary_len as usize];
    file.seek(SeekFrom::Start(recording.summary_start))
        .map_err(read_io)?;
    file.read_exact(&mut summary).map_err(read_io)?;
    Ok((file, data_end_at, summary))
}

/// The summary offset of each group of summary records, the footer and the closing magic. The
/// footer's CRC covers the summary section from its start through the footer's own fields
/// before the CRC, so `out`'s CRC must have started at the summary.
fn write_offsets_and_footer(
    out: &mut Crc32Writer<BufWriter<File>>,
    offsets: &[(u8, u64, u64)],
    summary_start: u64,
    summary_offset_start: u64,
) -> std::io::Result<()> {
    for (opcode, start, length) in offsets.iter().copied() {
        let mut body = vec![opcode];
        body.extend_from_slice(&start.to_le_bytes());
        body.extend_from_slice(&length.to_le_bytes());
        record(out, OP_SUMMARY_OFFSET, &body)?;
    }
    out.write_all(&[OP_FOOTER])?;
    out.write_all(&20u64.to_le_bytes())?;
    out.write_all(&summary_start.to_le_bytes())?;
    out.write_all(&summary_offset_start.to_le_bytes())?;
    let crc = out.take_crc();
    out.write_all(&crc.to_le_bytes())?;
    out.write_all(MAGIC)
}

/// An Attachment record's body.
fn attachment_body(name: &str, media_type: &str, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::with_capacity(data.len() + 64);
    body.extend_from_slice(&0u64.to_le_bytes()); // log_time
    body.extend_from_slice(&0u64.to_le_bytes()); // create_time
    string(&mut body, name);
    string(&mut body, media_type);
    body.extend_from_slice(&(data.len() as u64).to_le_bytes());
    body.extend_from_slice(data);
    // The CRC of every field before it.
    let crc = crc32fast::hash(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

fn copy_with_attachment(
    path: &Path,
    tmp: &Path,
    name: &str,
    media_type: &str,
    data: &[u8],
) -> Result<(), AttachError> {
    let recording = Recording::open(path)?;
    if recording.attachment_names().any(|n| n == name) {
        return Err(AttachError::Exists {
            path: path.to_path_buf(),
            name: name.into(),
        });
    }
    let (layout, read_io) = (layout_error(path), io_error(path));
    let (mut file, data_end_at, summary) = data_end_and_summary(path, &recording)?;
    let groups = records(&summary).ok_or_else(|| layout("the summary section is malformed"))?;

    let io = io_error(tmp);
    let mut out = Crc32Writer::new(BufWriter::with_capacity(
        1 << 20,
        File::create(tmp).map_err(io)?,
    ));
    file.seek(SeekFrom::Start(0)).map_err(read_io)?;
    let copied = std::io::copy(&mut (&mut file).take(data_end_at), &mut out).map_err(io)?;
    if copied != data_end_at {
        return Err(layout("the file changed while it was copied"));
    }
    let body = attachment_body(name, media_type, data);
    let attachment_at = data_end_at;
    let attachment_len = record(&mut out, OP_ATTACHMENT, &body).map_err(io)?;
    let mut at = attachment_at + attachment_len;
    // The data section's CRC covers every byte before the data-end record, magic included.
    let data_crc = out.take_crc();
    at += record(&mut out, OP_DATA_END, &data_crc.to_le_bytes()).map_err(io)?;
    out.take_crc();

    let mut index = Vec::new();
    for v in [attachment_at, attachment_len, 0, 0, data.len() as u64] {
        index.extend_from_slice(&v.to_le_bytes());
    }
    string(&mut index, name);
    string(&mut index, media_type);
    let summary_start = at;
    // Groups of records by opcode, in order: (opcode, start, length).
    let mut offsets: Vec<(u8, u64, u64)> = Vec::new();
    let last_index = groups.iter().rposition(|g| g.0 == OP_ATTACHMENT_INDEX);
    let mut write =
        |out: &mut Crc32Writer<BufWriter<File>>, opcode: u8, body: &[u8], at: &mut u64| {
            let n = record(out, opcode, body)?;
            match offsets.last_mut() {
                Some(g) if g.0 == opcode => g.2 += n,
                _ => offsets.push((opcode, *at, n)),
            }
            *at += n;
            Ok::<(), std::io::Error>(())
        };
    let mut inserted = false;
    for (k, &(opcode, body)) in groups.iter().enumerate() {
        if opcode == OP_SUMMARY_OFFSET || opcode == OP_FOOTER {
            continue;
        }
        if opcode == OP_STATISTICS && body.len() >= STATISTICS_ATTACHMENT_COUNT.end {
            let mut stats = body.to_vec();
            let r = STATISTICS_ATTACHMENT_COUNT;
            let n = u32::from_le_bytes(stats[r.clone()].try_into().unwrap_or_default());
            stats[r].copy_from_slice(&(n + 1).to_le_bytes());
            write(&mut out, opcode, &stats, &mut at).map_err(io)?;
        } else {
            write(&mut out, opcode, body, &mut at).map_err(io)?;
        }
        if Some(k) == last_index {
            write(&mut out, OP_ATTACHMENT_INDEX, &index, &mut at).map_err(io)?;
            inserted = true;
        }
    }
    if !inserted {
        write(&mut out, OP_ATTACHMENT_INDEX, &index, &mut at).map_err(io)?;
    }
    write_offsets_and_footer(&mut out, &offsets, summary_start, at).map_err(io)?;
    out.inner
        .into_inner()
        .map_err(|e| io(e.into_error()))?
        .sync_all()
        .map_err(io)?;
    // The copy must read back as a whole recording before it replaces the original.
    Recording::open(tmp)?.attachment(name)?;
    Ok(())
}

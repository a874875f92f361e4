//! Reading a recording back: its structure checked record by record first, so a truncated or
//! corrupt file is refused naming the offset and what was expected there, then its messages
//! streamed from the file and decoded by topic.

use crate::schema::{self, CommandRecord, StateRecord, TickRecord};
use crate::schema::{COMMAND_TOPIC, MEASUREMENT_TOPIC, STATE_TOPIC, TICK_TOPIC};
use crate::wire::DecodeError;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use swarm_model::messages::Measurement;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";
const FOOTER_OPCODE: u8 = 0x02;
const CHUNK_OPCODE: u8 = 0x06;

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} is no MCAP file: byte 0 should start the magic 89 4D 43 41 50 30 0D 0A", path.display())]
    NotMcap { path: PathBuf },
    #[error(
        "{} is cut short at byte {len}: {expected} (the recording was not closed: a crash, a \
         kill or a full disk)", path.display()
    )]
    Truncated {
        path: PathBuf,
        len: u64,
        expected: String,
    },
    #[error("{} is corrupt at byte {offset}: {what}", path.display())]
    Corrupt {
        path: PathBuf,
        offset: u64,
        what: String,
    },
    #[error("{} cannot be read by the MCAP reader", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{}: message {index} on {topic} cannot be decoded", path.display())]
    Message {
        path: PathBuf,
        topic: String,
        index: u64,
        #[source]
        source: DecodeError,
    },
    #[error("{} has no attachment {name:?}", path.display())]
    MissingAttachment { path: PathBuf, name: String },
}

/// One decoded message of the recording's own topics.
#[derive(Clone, Debug, PartialEq)]
pub enum Recorded {
    Measurement(Box<Measurement>),
    Command(Box<CommandRecord>),
    Tick(TickRecord),
    State(StateRecord),
}

/// A recording whose structure was checked, read from its file as it is used: memory stays
/// at the size of one chunk, whatever the length of the recording.
pub struct Recording {
    path: PathBuf,
    /// Where the summary section and the summary offsets start, and the footer.
    pub(crate) summary_start: u64,
    pub(crate) summary_offset_start: u64,
    /// Where each chunk record starts, to name the one a read fails in.
    chunks: Vec<u64>,
    attachments: Vec<mcap::records::AttachmentIndex>,
    metadata: Vec<mcap::records::MetadataIndex>,
}

impl Recording {
    pub fn open(path: &Path) -> Result<Recording, ReadError> {
        let io = |source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = BufReader::new(File::open(path).map_err(io)?);
        let len = file.get_ref().metadata().map_err(io)?.len();
        let mut chunks = Vec::new();
        let footer_at = check_structure(path, &mut file, len, &mut chunks)?;
        // The footer's body: summary start, summary offset start, CRC.
        let footer = read_at(&mut file, footer_at + 9, 20).map_err(io)?;
        let summary_start = u64::from_le_bytes(footer[..8].try_into().unwrap_or_default());
        let summary_offset_start = u64::from_le_bytes(footer[8..16].try_into().unwrap_or_default());
        let mut recording = Recording {
            path: path.to_path_buf(),
            summary_start,
            summary_offset_start,
            chunks,
            attachments: Vec::new(),
            metadata: Vec::new(),
        };
        if summary_offset_start != 0
            && (summary_offset_start < summary_start || summary_offset_start > footer_at)
        {
            return Err(ReadError::Corrupt {
                path: path.to_path_buf(),
                offset: footer_at,
                what: format!(
                    "the footer puts the summary offsets at byte {summary_offset_start}, outside \
                     the summary ({summary_start}..{footer_at})"
                ),
            });
        }
        if summary_start == 0 || summary_start > footer_at {
            return Err(ReadError::Truncated {
                path: path.to_path_buf(),
                len,
                expected: "a summary section (every closed recording has one)".into(),
            });
        }
        let summary = read_at(
            &mut file,
            summary_start,
            (footer_at - summary_start) as usize,
        )
        .map_err(io)?;
        for record in mcap::read::LinearReader::sans_magic(&summary) {
            match record.map_err(|source| recording.mcap_error(source))? {
                mcap::records::Record::AttachmentIndex(a) => recording.attachments.push(a),
                mcap::records::Record::MetadataIndex(m) => recording.metadata.push(m),
                _ => {}
            }
        }
        Ok(recording)
    }

    fn mcap_error(&self, source: mcap::McapError) -> ReadError {
        ReadError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The names of the attachments.
    pub fn attachment_names(&self) -> impl Iterator<Item = &str> {
        self.attachments.iter().map(|a| a.name.as_str())
    }

    /// The bytes of the record an index points at, read as a file of its own.
    fn record(&self, offset: u64, length: u64) -> Result<Vec<u8>, ReadError> {
        let mut file = File::open(&self.path).map_err(|source| ReadError::Io {
            path: self.path.clone(),
            source,
        })?;
        read_at(&mut file, offset, length as usize).map_err(|source| ReadError::Io {
            path: self.path.clone(),
            source,
        })
    }

    /// The attachment an index points at, read from the file.
    fn read_attachment(
        &self,
        index: &mcap::records::AttachmentIndex,
    ) -> Result<mcap::Attachment<'static>, ReadError> {
        let bytes = self.record(index.offset, index.length)?;
        let local = mcap::records::AttachmentIndex {
            offset: 0,
            ..index.clone()
        };
        mcap::read::attachment(&bytes, &local)
            .map(|a| mcap::Attachment {
                log_time: a.log_time,
                create_time: a.create_time,
                name: a.name,
                media_type: a.media_type,
                data: a.data.into_owned().into(),
            })
            .map_err(|source| self.mcap_error(source))
    }

    /// Every attachment, with its name and media type.
    pub fn attachments(&self) -> Result<Vec<mcap::Attachment<'static>>, ReadError> {
        self.attachments
            .iter()
            .map(|index| self.read_attachment(index))
            .collect()
    }

    /// The attachment called `name` (only that one is read).
    pub fn attachment(&self, name: &str) -> Result<Vec<u8>, ReadError> {
        let index = self
            .attachments
            .iter()
            .find(|a| a.name == name)
            .ok_or_else(|| ReadError::MissingAttachment {
                path: self.path.clone(),
                name: name.into(),
            })?;
        Ok(self.read_attachment(index)?.data.into_owned())
    }

    /// Every metadata record.
    pub fn metadata_records(&self) -> Result<Vec<mcap::records::Metadata>, ReadError> {
        self.metadata
            .iter()
            .map(|index| {
                let bytes = self.record(index.offset, index.length)?;
                let local = mcap::records::MetadataIndex {
                    offset: 0,
                    ..index.clone()
                };
                mcap::read::metadata(&bytes, &local).map_err(|source| self.mcap_error(source))
            })
            .collect()
    }

    /// The metadata record called `name`, if any.
    pub fn metadata(&self, name: &str) -> Option<BTreeMap<String, String>> {
        self.metadata_records()
            .ok()?
            .into_iter()
            .find(|m| m.name == name)
            .map(|m| m.metadata)
    }

    /// Every message, undecoded, in file order; each chunk's CRC is checked before any of its
    /// messages is yielded.
    pub fn raw_messages(&self) -> Result<mcap::io::MessageReader<Counted>, ReadError> {
        Ok(self.counted_messages()?.0)
    }

    fn counted_messages(
        &self,
    ) -> Result<(mcap::io::MessageReader<Counted>, Rc<Cell<u64>>), ReadError> {
        let file = File::open(&self.path).map_err(|source| ReadError::Io {
            path: self.path.clone(),
            source,
        })?;
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true);
        let read = Rc::new(Cell::new(0));
        let counted = Counted {
            inner: BufReader::with_capacity(1 << 20, file),
            read: read.clone(),
        };
        Ok((
            mcap::io::MessageReader::new_with_options(counted, options),
            read,
        ))
    }

    /// The error of a failed read, naming the chunk it failed in (the last one read from).
    fn read_failed(&self, read: u64, source: mcap::McapError) -> ReadError {
        let chunk = self.chunks.iter().rev().find(|&&at| at < read);
        match chunk {
            Some(&offset) => ReadError::Corrupt {
                path: self.path.clone(),
                offset,
                what: format!("the chunk record there does not read back: {source}"),
            },
            None => self.mcap_error(source),
        }
    }

    /// Every message of the recording's own topics, decoded, in file order (tick order); the
    /// Foxglove topics are skipped.
    pub fn messages(&self) -> Result<Messages<'_>, ReadError> {
        let (stream, read) = self.counted_messages()?;
        Ok(Messages {
            recording: self,
            read,
            stream,
            counts: BTreeMap::new(),
        })
    }
}

fn read_at(file: &mut (impl Read + Seek), offset: u64, len: usize) -> std::io::Result<Vec<u8>> {
    file.seek(SeekFrom::Start(offset))?;
    let mut buf = vec![0u8; len];
    file.read_exact(&mut buf)?;
    Ok(buf)
}

/// A file reader that counts what it has read.
pub struct Counted {
    inner: BufReader<File>,
    read: Rc<Cell<u64>>,
}

impl Read for Counted {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read.set(self.read.get() + n as u64);
        Ok(n)
    }
}

pub struct Messages<'a> {
    recording: &'a Recording,
    read: Rc<Cell<u64>>,
    stream: mcap::io::MessageReader<Counted>,
    counts: BTreeMap<String, u64>,
}

/// A decoded message and its MCAP log time.
pub struct Entry {
    pub log_time: u64,
    pub publish_time: u64,
    pub message: Recorded,
}

impl Iterator for Messages<'_> {
    type Item = Result<Entry, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let m = match self.stream.next()? {
                Ok(m) => m,
                Err(source) => {
                    return Some(Err(self.recording.read_failed(self.read.get(), source)))
                }
            };
            let topic = m.channel.topic.as_str();
            let decoded = match topic {
                MEASUREMENT_TOPIC => {
                    schema::decode_measurement(&m.data).map(|x| Recorded::Measurement(Box::new(x)))
                }
                COMMAND_TOPIC => {
                    schema::decode_command(&m.data).map(|x| Recorded::Command(Box::new(x)))
                }
                TICK_TOPIC => schema::decode_tick(&m.data).map(Recorded::Tick),
                STATE_TOPIC => schema::decode_state(&m.data).map(Recorded::State),
                _ => continue,
            };
            let index = self.counts.entry(topic.to_string()).or_insert(0);
            *index += 1;
            return Some(
                decoded
                    .map(|message| Entry {
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                        message,
                    })
                    .map_err(|source| ReadError::Message {
                        path: self.recording.path.clone(),
                        topic: topic.to_string(),
                        index: *index,
                        source,
                    }),
            );
        }
    }
}

/// Walks the top-level records (opcode, length, body) from the magic to the footer, reading
/// only their headers, so that a file cut short or overwritten is refused at the byte where it
/// goes wrong. Returns where the footer record starts.
fn check_structure(
    path: &Path,
    file: &mut BufReader<File>,
    len: u64,
    chunks: &mut Vec<u64>,
) -> Result<u64, ReadError> {
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let truncated = |expected: String| ReadError::Truncated {
        path: path.to_path_buf(),
        len,
        expected,
    };
    let corrupt = |offset: u64, what: String| ReadError::Corrupt {
        path: path.to_path_buf(),
        offset,
        what,
    };
    let head = read_at(file, 0, MAGIC.len().min(len as usize)).map_err(io)?;
    if !MAGIC.starts_with(&head) {
        return Err(ReadError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    if head.len() < MAGIC.len() {
        return Err(truncated("the 8-byte MCAP magic".into()));
    }
    let mut at = MAGIC.len() as u64;
    let mut header = [0u8; 9];
    loop {
        if at == len {
            return Err(truncated(
                "a record: the footer has not been reached".into(),
            ));
        }
        if len - at < 9 {
            return Err(truncated(format!(
                "a record header (opcode and length) at byte {at}"
            )));
        }
        file.read_exact(&mut header).map_err(io)?;
        let opcode = header[0];
        let mut length = [0u8; 8];
        length.copy_from_slice(&header[1..]);
        let length = u64::from_le_bytes(length);
        let left = len - at - 9;
        if opcode == 0 || (opcode > 0x0f && opcode < 0x80) {
            return Err(corrupt(
                at,
                format!("opcode {opcode:#04x} is no MCAP record"),
            ));
        }
        if length > left {
            return Err(truncated(format!(
                "the record at byte {at} (opcode {opcode:#04x}) needs {length} bytes but {left} are left"
            )));
        }
        if opcode == FOOTER_OPCODE {
            let end = at + 9 + length;
            let rest = read_at(file, end, (len - end) as usize).map_err(io)?;
            if rest == MAGIC {
                return Ok(at);
            }
            if MAGIC.starts_with(&rest) {
                return Err(truncated(format!("the closing magic at byte {end}")));
            }
            return Err(corrupt(
                end,
                "the closing magic should follow the footer".into(),
            ));
        }
        if opcode == CHUNK_OPCODE {
            chunks.push(at);
        }
        file.seek_relative(length as i64).map_err(io)?;
        at += 9 + length;
    }
}

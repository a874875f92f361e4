//! ROS 1 serialization, the message encoding of the recording's own topics: little-endian
//! primitives packed without padding, fixed arrays inline, variable arrays and strings behind a
//! `u32` count. Foxglove and every MCAP tool decode it from the text schema alone.

/// Appends ROS 1 serialized fields to a reused buffer (it only grows to the largest message).
pub struct Encoder<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> Encoder<'a> {
    /// Clears `out` and encodes into it.
    pub fn new(out: &'a mut Vec<u8>) -> Encoder<'a> {
        out.clear();
        Encoder { out }
    }

    /// Encodes after what `out` holds already.
    pub fn append(out: &'a mut Vec<u8>) -> Encoder<'a> {
        Encoder { out }
    }

    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.out.push(v);
        self
    }

    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.out.extend_from_slice(&v.to_le_bytes());
        self
    }

    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.out.extend_from_slice(&v.to_le_bytes());
        self
    }

    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.out.extend_from_slice(&v.to_le_bytes());
        self
    }

    pub fn f64x3(&mut self, v: [f64; 3]) -> &mut Self {
        self.f64(v[0]).f64(v[1]).f64(v[2])
    }

    /// The element count of a variable-length array.
    pub fn count(&mut self, n: usize) -> &mut Self {
        self.u32(n as u32)
    }
}

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("the message ends at byte {len} but {what} needs {needed} more at byte {at}")]
    Truncated {
        what: &'static str,
        at: usize,
        needed: usize,
        len: usize,
    },
    #[error("{what} at byte {at} is {value}, which is no valid value")]
    BadValue {
        what: &'static str,
        at: usize,
        value: u64,
    },
    #[error("{extra} bytes are left after the message's last field")]
    TrailingBytes { extra: usize },
}

/// Reads ROS 1 serialized fields, naming the field and its offset when the bytes run out.
pub struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Decoder<'a> {
    pub fn new(bytes: &'a [u8]) -> Decoder<'a> {
        Decoder { bytes, at: 0 }
    }

    fn take<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], DecodeError> {
        let end = self.at + N;
        let Some(slice) = self.bytes.get(self.at..end) else {
            return Err(DecodeError::Truncated {
                what,
                at: self.at,
                needed: N,
                len: self.bytes.len(),
            });
        };
        self.at = end;
        let mut out = [0u8; N];
        out.copy_from_slice(slice);
        Ok(out)
    }

    /// Where the next field starts.
    pub fn offset(&self) -> usize {
        self.at
    }

    pub fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take::<1>(what)?[0])
    }

    pub fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.take(what)?))
    }

    pub fn u64(&mut self, what: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take(what)?))
    }

    pub fn f64(&mut self, what: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.take(what)?))
    }

    pub fn f64x3(&mut self, what: &'static str) -> Result<[f64; 3], DecodeError> {
        Ok([self.f64(what)?, self.f64(what)?, self.f64(what)?])
    }

    /// A variable-length array's count, refused when its elements of `element_size` bytes each
    /// cannot fit in what is left (so a corrupt count never allocates wildly).
    pub fn count(&mut self, what: &'static str, element_size: usize) -> Result<usize, DecodeError> {
        let at = self.at;
        let n = self.u32(what)? as usize;
        let left = self.bytes.len() - self.at;
        if n.saturating_mul(element_size) > left {
            return Err(DecodeError::Truncated {
                what,
                at,
                needed: n * element_size,
                len: self.bytes.len(),
            });
        }
        Ok(n)
    }

    /// A byte that must be one of an enum's values.
    pub fn enumerated<T>(
        &mut self,
        what: &'static str,
        from: impl FnOnce(u8) -> Option<T>,
    ) -> Result<T, DecodeError> {
        let at = self.at;
        let v = self.u8(what)?;
        from(v).ok_or(DecodeError::BadValue {
            what,
            at,
            value: u64::from(v),
        })
    }

    /// Every byte was read.
    pub fn finish(self) -> Result<(), DecodeError> {
        match self.bytes.len() - self.at {
            0 => Ok(()),
            extra => Err(DecodeError::TrailingBytes { extra }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_read_back_and_a_short_message_names_the_field() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf)
            .u8(7)
            .u32(1 << 20)
            .u64(u64::MAX)
            .f64(-0.0)
            .f64x3([f64::MIN_POSITIVE, 1e300, -2.5])
            .count(0);
        assert_eq!(buf.len(), 1 + 4 + 8 + 8 + 24 + 4);
        let mut d = Decoder::new(&buf);
        assert_eq!(d.u8("a").unwrap(), 7);
        assert_eq!(d.u32("b").unwrap(), 1 << 20);
        assert_eq!(d.u64("c").unwrap(), u64::MAX);
        assert_eq!(d.f64("d").unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(d.f64x3("e").unwrap(), [f64::MIN_POSITIVE, 1e300, -2.5]);
        assert_eq!(d.count("f", 8).unwrap(), 0);
        d.finish().unwrap();

        let mut d = Decoder::new(&buf[..10]);
        d.u8("a").unwrap();
        d.u32("b").unwrap();
        assert_eq!(
            d.u64("tick"),
            Err(DecodeError::Truncated {
                what: "tick",
                at: 5,
                needed: 8,
                len: 10
            })
        );
    }

    #[test]
    fn a_corrupt_count_is_refused_before_anything_is_allocated() {
        let mut buf = Vec::new();
        Encoder::new(&mut buf).u32(u32::MAX).u64(1);
        let mut d = Decoder::new(&buf);
        assert!(matches!(
            d.count("neighbours", 52),
            Err(DecodeError::Truncated {
                what: "neighbours",
                ..
            })
        ));
    }
}

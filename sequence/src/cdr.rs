//! A minimal little-endian CDR (XCDR1) encoder and decoder for the ROS 2 messages the bag
//! carries.
//!
//! Hand-written because the messages are few and fixed, and a serde-based CDR crate would
//! still need the ROS message structs written out; alignment is relative to the end of the
//! 4-byte encapsulation header, as rmw_fastrtps/cyclonedds expect.

/// Builds one CDR-encoded message.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buffer: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// Starts a message with the CDR_LE encapsulation header.
    pub fn new() -> Self {
        Self { buffer: vec![0x00, 0x01, 0x00, 0x00] }
    }

    fn align(&mut self, n: usize) {
        let offset = self.buffer.len() - 4;
        let pad = (n - offset % n) % n;
        self.buffer.extend(std::iter::repeat_n(0u8, pad));
    }

    /// Appends a u8.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buffer.push(v);
        self
    }

    /// Appends a u32.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buffer.extend(v.to_le_bytes());
        self
    }

    /// Appends an i32.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buffer.extend(v.to_le_bytes());
        self
    }

    /// Appends an f64.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buffer.extend(v.to_le_bytes());
        self
    }

    /// Appends a string (length including the NUL terminator, bytes, NUL).
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buffer.extend(s.as_bytes());
        self.buffer.push(0);
        self
    }

    /// Appends a byte sequence (`uint8[]`).
    pub fn bytes(&mut self, data: &[u8]) -> &mut Self {
        self.u32(data.len() as u32);
        self.buffer.extend(data);
        self
    }

    /// Appends a fixed-size f64 array.
    pub fn f64_array(&mut self, values: &[f64]) -> &mut Self {
        for &v in values {
            self.f64(v);
        }
        self
    }

    /// Appends an unbounded f64 sequence.
    pub fn f64_sequence(&mut self, values: &[f64]) -> &mut Self {
        self.u32(values.len() as u32);
        self.f64_array(values)
    }

    /// Appends a `std_msgs/Header`.
    pub fn header(&mut self, timestamp_ns: i64, frame_id: &str) -> &mut Self {
        let sec = timestamp_ns.div_euclid(1_000_000_000);
        let nanosec = timestamp_ns.rem_euclid(1_000_000_000);
        self.i32(sec as i32).u32(nanosec as u32).string(frame_id)
    }

    /// The encoded bytes.
    pub fn finish(self) -> Vec<u8> {
        self.buffer
    }
}

/// Reads one CDR-encoded message (little- or big-endian encapsulation); every read checks
/// the length, so a truncated message is an error, never a panic.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    payload: &'a [u8],
    offset: usize,
    little_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Starts after the 4-byte encapsulation header (CDR_LE or CDR_BE).
    pub fn new(bytes: &'a [u8]) -> Result<Self, String> {
        let little_endian = match bytes.get(..2) {
            Some([0x00, 0x01]) => true,
            Some([0x00, 0x00]) => false,
            Some(other) => return Err(format!("unknown CDR encapsulation {other:02x?}")),
            None => return Err("empty message".into()),
        };
        let payload = bytes.get(4..).ok_or("message shorter than its CDR header")?;
        Ok(Self { payload, offset: 0, little_endian })
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        self.offset = self.offset.div_ceil(N) * N;
        let bytes =
            self.payload.get(self.offset..self.offset + N).ok_or_else(|| format!("message truncated at byte {}", self.offset + 4))?;
        self.offset += N;
        let mut a = [0u8; N];
        a.copy_from_slice(bytes);
        if !self.little_endian {
            a.reverse();
        }
        Ok(a)
    }

    /// Reads a u8.
    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take::<1>()?[0])
    }

    /// Reads a u32.
    pub fn u32(&mut self) -> Result<u32, String> {
        self.take::<4>().map(u32::from_le_bytes)
    }

    /// Reads an i32.
    pub fn i32(&mut self) -> Result<i32, String> {
        self.take::<4>().map(i32::from_le_bytes)
    }

    /// Reads an f64.
    pub fn f64(&mut self) -> Result<f64, String> {
        self.take::<8>().map(f64::from_le_bytes)
    }

    /// Reads a byte sequence (`uint8[]`) without copying.
    pub fn bytes(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()? as usize;
        let data = self
            .payload
            .get(self.offset..self.offset + n)
            .ok_or_else(|| format!("a {n}-byte sequence runs past the end of the message"))?;
        self.offset += n;
        Ok(data)
    }

    /// Reads a string (length with the NUL terminator, bytes, NUL).
    pub fn string(&mut self) -> Result<String, String> {
        let bytes = self.bytes()?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| "a string is not UTF-8".to_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_is_relative_to_payload_start() {
        let mut w = CdrWriter::new();
        w.u8(1).f64(2.0);
        let bytes = w.finish();
        // 4 header + 1 + 7 padding + 8
        assert_eq!(bytes.len(), 20);
        assert_eq!(&bytes[12..20], &2.0f64.to_le_bytes());
        let mut w = CdrWriter::new();
        w.string("ab");
        assert_eq!(w.finish(), vec![0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
    }

    #[test]
    fn the_reader_reads_what_the_writer_wrote_and_rejects_truncation() {
        let mut w = CdrWriter::new();
        w.header(1_500_000_123, "cam0").u8(7).f64(-2.5).bytes(&[1, 2, 3]).u32(9);
        let bytes = w.finish();
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!((r.i32().unwrap(), r.u32().unwrap(), r.string().unwrap()), (1, 500_000_123, "cam0".to_owned()));
        assert_eq!((r.u8().unwrap(), r.f64().unwrap(), r.bytes().unwrap(), r.u32().unwrap()), (7, -2.5, &[1u8, 2, 3][..], 9));
        assert!(r.u8().unwrap_err().contains("truncated"));
        let mut short = CdrReader::new(&bytes[..bytes.len() - 4]).unwrap();
        let (_, _, _, _, _) = (short.i32(), short.u32(), short.string(), short.u8(), short.f64());
        assert!(short.bytes().is_ok());
        assert!(short.u32().is_err());
        assert!(CdrReader::new(&[0x07, 0x07, 0, 0]).is_err());
    }
}

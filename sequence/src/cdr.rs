//! A minimal little-endian CDR (XCDR1) encoder for the ROS 2 messages the bag carries.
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
}

//! Readout timing of a rolling-shutter focal plane (TRGS-SLAM §2):
//! t(x, y) = t₀ + y·line_time + x·pixel_time, global shutter when both delays are zero.
//! The frame timestamp is the middle of the readout.

/// Readout schedule of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readout {
    /// Readout time of pixel (0, 0), s.
    pub first_row_s: f64,
    /// Row-to-row delay, s.
    pub line_time_s: f64,
    /// Column-to-column delay, s.
    pub pixel_time_s: f64,
}

impl Readout {
    /// Readout time of pixel (col, row), s.
    #[inline]
    pub fn time_s(&self, col: usize, row: usize) -> f64 {
        self.first_row_s + row as f64 * self.line_time_s + col as f64 * self.pixel_time_s
    }

    /// Middle of the readout (the frame timestamp), s.
    pub fn mid_s(&self, width: usize, height: usize) -> f64 {
        0.5 * (self.time_s(0, 0) + self.time_s(width - 1, height - 1))
    }

    /// Time from the first to the last pixel, s.
    pub fn duration_s(&self, width: usize, height: usize) -> f64 {
        self.time_s(width - 1, height - 1) - self.first_row_s
    }
}

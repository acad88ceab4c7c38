//! Classical image operations of the PI-EAT-SLAM front end, each written to agree with
//! OpenCV's definition (the conformance tests in `tests/conformance/test_opencv.py` use
//! `opencv-python-headless` as the oracle):
//!
//! - [`clahe`]: contrast-limited adaptive histogram equalisation (Zuiderveld 1994);
//! - [`bilateral`]: the bilateral filter (Tomasi & Manduchi 1998);
//! - [`canny`]: Sobel gradients, non-maximum suppression and hysteresis (Canny 1986);
//! - [`klt`]: pyramidal Lucas–Kanade point tracking (Bouguet 2001).
//!
//! Hand-written rather than bound to OpenCV: the SLAM crate must build with cargo alone on a
//! laptop or CI machine (no system OpenCV, no C++ toolchain), and these four operations are
//! small; OpenCV stays the test oracle.

pub mod bilateral;
pub mod canny;
pub mod clahe;
pub mod klt;

/// A single-channel image, row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image<T> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width × height` values, row by row.
    pub data: Vec<T>,
}

/// An 8-bit grey image.
pub type Gray8 = Image<u8>;

impl<T: Copy + Default> Image<T> {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }

    /// The value at column `x`, row `y`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }
}

/// OpenCV's `BORDER_REFLECT_101` index (`gfedcb|abcdefgh|gfedcba`) for `i` in any range.
#[inline]
pub fn reflect_101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let mut i = i.rem_euclid(period);
    if i >= n {
        i = period - i;
    }
    i as usize
}

/// OpenCV's `BORDER_REPLICATE` index (`aaaaaa|abcdefgh|hhhhhhh`).
#[inline]
pub fn replicate(i: isize, n: usize) -> usize {
    i.clamp(0, n as isize - 1) as usize
}

/// Rounds half away from zero and saturates to 0..=255, as OpenCV's `saturate_cast<uchar>`
/// of a float (which uses round-half-to-even through `cvRound`; the two differ only at
/// exact halves).
#[inline]
pub fn saturate_u8(v: f32) -> u8 {
    v.round_ties_even().clamp(0.0, 255.0) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn borders_follow_opencv() {
        let r: Vec<usize> = (-3..8).map(|i| reflect_101(i, 5)).collect();
        assert_eq!(r, vec![3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
        let r: Vec<usize> = (-2..7).map(|i| replicate(i, 5)).collect();
        assert_eq!(r, vec![0, 0, 0, 1, 2, 3, 4, 4, 4]);
        assert_eq!(saturate_u8(2.5), 2);
        assert_eq!(saturate_u8(-3.0), 0);
        assert_eq!(saturate_u8(300.0), 255);
    }
}

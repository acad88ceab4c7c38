//! Tile binning: every visible splat is listed in each 16×16 tile its opacity-aware box
//! touches, and each tile's list is sorted front to back by (depth, splat index) — a total
//! order, so the result is the same on any number of threads and equals a global depth sort.

use crate::raster::projection::Splat;
use crate::real::Real;
use rayon::prelude::*;

/// Tile side, px.
pub const TILE: usize = 16;

/// The pixels a splat can touch (inclusive), clipped to the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PixelBox {
    /// First column.
    pub x0: u32,
    /// Last column.
    pub x1: u32,
    /// First row.
    pub y0: u32,
    /// Last row.
    pub y1: u32,
}

/// Pixels whose centres (x + ½, y + ½) lie inside the splat's box; `None` if there are none.
pub fn pixel_box<R: Real>(s: &Splat<R>, width: usize, height: usize) -> Option<PixelBox> {
    let half = R::of(0.5);
    let lo_x = (s.mean2d[0] - s.extent[0] - half).ceil().f64().max(0.0);
    let hi_x = (s.mean2d[0] + s.extent[0] - half).floor().f64().min(width as f64 - 1.0);
    let lo_y = (s.mean2d[1] - s.extent[1] - half).ceil().f64().max(0.0);
    let hi_y = (s.mean2d[1] + s.extent[1] - half).floor().f64().min(height as f64 - 1.0);
    (lo_x <= hi_x && lo_y <= hi_y).then_some(PixelBox { x0: lo_x as u32, x1: hi_x as u32, y0: lo_y as u32, y1: hi_y as u32 })
}

/// Per-tile, depth-sorted lists of splat indices.
#[derive(Debug, Clone, Default)]
pub struct TileLists {
    /// Tiles per row.
    pub tiles_x: usize,
    /// Tile rows.
    pub tiles_y: usize,
    /// Start of each tile's list in `entries` (len tiles + 1).
    pub offsets: Vec<usize>,
    /// Splat indices, tile after tile.
    pub entries: Vec<u32>,
}

impl TileLists {
    /// The sorted list of tile `t`.
    pub fn list(&self, t: usize) -> &[u32] {
        &self.entries[self.offsets[t]..self.offsets[t + 1]]
    }
}

/// Bins splats (with their pixel boxes) into tiles.
pub fn bin<R: Real>(splats: &[Splat<R>], boxes: &[PixelBox], width: usize, height: usize) -> TileLists {
    let tiles_x = width.div_ceil(TILE);
    let tiles_y = height.div_ceil(TILE);
    let n_tiles = tiles_x * tiles_y;
    let mut counts = vec![0usize; n_tiles + 1];
    for b in boxes {
        for ty in b.y0 as usize / TILE..=b.y1 as usize / TILE {
            for tx in b.x0 as usize / TILE..=b.x1 as usize / TILE {
                counts[ty * tiles_x + tx + 1] += 1;
            }
        }
    }
    for t in 0..n_tiles {
        counts[t + 1] += counts[t];
    }
    let offsets = counts;
    let mut cursor = offsets.clone();
    let mut entries = vec![0u32; offsets[n_tiles]];
    for (i, b) in boxes.iter().enumerate() {
        for ty in b.y0 as usize / TILE..=b.y1 as usize / TILE {
            for tx in b.x0 as usize / TILE..=b.x1 as usize / TILE {
                let t = ty * tiles_x + tx;
                entries[cursor[t]] = i as u32;
                cursor[t] += 1;
            }
        }
    }
    let mut slices: Vec<&mut [u32]> = Vec::with_capacity(n_tiles);
    let mut rest = entries.as_mut_slice();
    for t in 0..n_tiles {
        let (head, tail) = rest.split_at_mut(offsets[t + 1] - offsets[t]);
        slices.push(head);
        rest = tail;
    }
    slices.par_iter_mut().for_each(|list| {
        list.sort_unstable_by(|&a, &b| {
            splats[a as usize].depth.partial_cmp(&splats[b as usize].depth).unwrap_or(std::cmp::Ordering::Equal).then(a.cmp(&b))
        });
    });
    TileLists { tiles_x, tiles_y, offsets, entries }
}

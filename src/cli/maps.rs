//! `isotherm map-convert` and `isotherm map-info`: 3DGS PLY maps.

use anyhow::Result;
use isotherm_slam::mapping::ply;
use isotherm_slam::GaussianMap;
use std::path::PathBuf;

/// Read a 3DGS PLY map (ours or another tool's) and write it in isotherm's layout.
#[derive(clap::Args)]
pub struct MapConvertArgs {
    /// Input PLY.
    input: PathBuf,
    /// Output PLY.
    output: PathBuf,
}

impl MapConvertArgs {
    pub fn run(self) -> Result<()> {
        let map: GaussianMap<f32> = ply::read(&self.input)?;
        ply::write(&self.output, &map)?;
        println!("{}: {} Gaussians", self.output.display(), map.len());
        Ok(())
    }
}

/// Print a summary of a 3DGS PLY map.
#[derive(clap::Args)]
pub struct MapInfoArgs {
    /// PLY file.
    map: PathBuf,
}

impl MapInfoArgs {
    pub fn run(self) -> Result<()> {
        let map: GaussianMap<f32> = ply::read(&self.map)?;
        println!("{}", isotherm::bench_raster::map_summary(&map));
        Ok(())
    }
}

//! The mapper thread: mapping (§IV.E) of the window runs from one keyframe to the next
//! alongside tracking, and is joined at the next keyframe.
//!
//! Its parallel work runs in a rayon pool of its own: in the shared global pool, the
//! tracker's renders and KLT queued behind the mapper's tasks and took up to 8× longer on
//! sequences with frequent keyframes (measured: `BENCHMARKS.md`). With separate pools the
//! operating system shares the cores between the two. Results do not depend on it
//! (deterministic whatever the thread count).

use crate::mapping::map_state::{Keyframe, MapState, MappingParams, MappingTiming};
use crate::raster::camera::View;
use crate::raster::Backend;
use crate::{Result, SlamError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

/// The map and the thread that may be optimising it.
pub(crate) struct Mapper {
    /// The map when no job runs (after [`Mapper::join`]).
    pub state: MapState,
    /// Mapping times summed over the joined jobs.
    pub totals: MappingTiming,
    pool: Arc<rayon::ThreadPool>,
    job: Option<JoinHandle<(MapState, Result<MappingTiming>)>>,
}

impl Mapper {
    /// An empty map rendered through `backend`, and the mapper's thread pool.
    pub fn new(backend: Backend) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(rayon::current_num_threads())
            .thread_name(|i| format!("isotherm-mapper-{i}"))
            .build()
            .map_err(|e| SlamError::Invalid(format!("starting the mapper's threads: {e}")))?;
        let state = MapState::new(backend);
        Ok(Self { state, totals: MappingTiming::default(), pool: Arc::new(pool), job: None })
    }

    /// Starts optimising the map (taken from `state`) on the window, with random past
    /// keyframes drawn from `all`.
    pub fn spawn(
        &mut self,
        window: Vec<Arc<Keyframe>>,
        all: Vec<Arc<Keyframe>>,
        view: View,
        iterations: usize,
        params: MappingParams,
        seed: u64,
    ) {
        let mut state = std::mem::take(&mut self.state);
        let pool = self.pool.clone();
        self.job = Some(std::thread::spawn(move || {
            let timing = pool.install(|| state.optimise(&window, &all, &view.intrinsics, iterations, &params, seed));
            (state, timing)
        }));
    }

    /// Waits for the running job, if any, and adopts its map; returns the wait, ms.
    pub fn join(&mut self) -> Result<f64> {
        let start = Instant::now();
        if let Some(job) = self.job.take() {
            let (state, timing) = job.join().map_err(|_| SlamError::Invalid("the mapping thread panicked".into()))?;
            self.state = state;
            let timing = timing?;
            self.totals.mapping_ms += timing.mapping_ms;
            self.totals.smoothing_ms += timing.smoothing_ms;
            self.totals.iterations += timing.iterations;
        }
        Ok(start.elapsed().as_secs_f64() * 1e3)
    }
}

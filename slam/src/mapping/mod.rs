//! # Mapping
//!
//! The Gaussian map as it is optimised: [`map_state`] (the map with its ids and
//! bookkeeping, keyframes, densification from depth, pruning, the windowed optimisation of
//! PI-EAT-SLAM's Eq. 18), the losses ([`e_smooth`], Eqs. 16–17), the optimisers ([`optim`]:
//! Adam for the map, the pose and scalars), the rendering modules of PI-EAT-SLAM §IV.D
//! ([`rendering_modules`]: ATF Eq. 14, TCM Eq. 15) and 3DGS PLY maps ([`ply`]).

pub mod e_smooth;
pub mod map_state;
pub mod optim;
pub mod ply;
pub mod rendering_modules;

//! Which instruction set the hand-vectorised kernels (the rasterizer's tiles, KLT) run: the
//! AVX2 + FMA builds where the processor has them, else the baseline builds. Both give
//! identical bits (see `raster/simd.rs`), so the choice changes speed only.

/// Whether the AVX2 instantiation runs: detected once; `ISOTHERM_SIMD=baseline` turns it off.
pub fn use_avx2() -> bool {
    static CHOICE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *CHOICE.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::env::var("ISOTHERM_SIMD").map_or(true, |v| v != "baseline")
                && std::is_x86_feature_detected!("avx2")
                && std::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

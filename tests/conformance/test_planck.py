"""Band radiance against colour-science's planck_law integrated over 8–14 µm (acceptance 1)."""
import numpy as np
from colour.colorimetry import planck_law

from conftest import band_radiance


def test_band_radiance_matches_colour_science_within_0_1_percent():
    temperatures = [250.0, 300.0, 350.0, 500.0]
    ours, _ = band_radiance(temperatures)
    wavelengths_m = np.linspace(8e-6, 14e-6, 60001)
    for t, l in zip(temperatures, ours):
        spectral = planck_law(wavelengths_m, t)  # W·sr⁻¹·m⁻²·m⁻¹
        reference = np.trapezoid(spectral, wavelengths_m)
        assert abs(l - reference) / reference < 1e-3, (t, l, reference)

"""Track irregularities against docs/irregularities.md written out here, not against the module.

* Transcription: every spectrum's PSD (German low/high, FRA classes 1-6; four channels) at a few
  wavelengths against the formulas and constants as docs/irregularities.md prints them, typed in
  again below. The Welch tests of test_irregularities.py compare the generated samples with
  ``psd`` itself, so they cannot see a wrong ``psd`` (a factor in the cross level, say).
* The fade-in: the faded sample is ramp(s) x(s) with ramp = (1 - cos(pi s / L)) / 2 on [0, L],
  so its exact derivative is ramp x' + ramp' x (product rule), with the unfaded sample's exact
  derivative x'. Tolerance: round-off.

Tolerances: the documented constants are typed with the digits printed in the doc, the same
digits as the module, so the PSDs agree to round-off (1e-13 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_wr.track.irregularities import IrregularityConfig, generate_channels, psd

# docs/irregularities.md, "German high-speed spectra"
OC, OR, OS, B = 0.8246, 0.0206, 0.438, 0.75
GERMAN_DOC = {"german-low": (4.032e-7, 2.119e-7, 5.32e-8), "german-high": (1.08e-6, 6.125e-7, 1.032e-7)}
# docs/irregularities.md, "FRA classes": A_v, A_a [cm^2 rad/m], Omega_s, Omega_c [rad/m]; k = 0.25
FRA_DOC = {
    1: (1.2107, 3.3634, 0.6046, 0.8245),
    2: (1.0181, 1.2107, 0.9308, 0.8245),
    3: (0.6816, 0.4128, 0.8520, 0.8245),
    4: (0.5376, 0.3027, 1.1312, 0.8245),
    5: (0.2095, 0.0762, 0.8209, 0.8245),
    6: (0.0339, 0.0339, 0.4380, 0.8245),
}
WAVELENGTHS_M = np.array([1.0, 3.0, 10.0, 30.0, 120.0])


def _german(av, aa, ag, w):
    w2 = w * w
    base = OC**2 / ((w2 + OR**2) * (w2 + OC**2))
    high = w2 / (w2 + OS**2)
    return {"vertical": av * base, "alignment": aa * base, "cross_level": av / B**2 * base * high,
            "gauge": ag * base * high}


def _fra(av, aa, os_, oc, w):
    k, cm2 = 0.25, 1e-4
    w2 = w * w
    sc = 4.0 * k * av * cm2 * oc**2 / ((w2 + oc**2) * (w2 + os_**2))
    return {"vertical": k * av * cm2 * oc**2 / (w2 * (w2 + oc**2)),
            "alignment": k * aa * cm2 * oc**2 / (w2 * (w2 + oc**2)), "cross_level": sc, "gauge": sc}


@pytest.mark.parametrize("source", [*GERMAN_DOC, *(f"fra-{c}" for c in FRA_DOC)])
def test_psd_is_the_documented_formula(source):
    w = 2.0 * math.pi / WAVELENGTHS_M
    if source in GERMAN_DOC:
        expected = _german(*GERMAN_DOC[source], w)
    else:
        expected = _fra(*FRA_DOC[int(source.split("-")[1])], w)
    for channel, values in expected.items():
        got = psd(source, channel, w)
        np.testing.assert_allclose(got, values, rtol=1e-13, atol=0, err_msg=f"{source} {channel}")


def test_fade_in_derivative_is_the_product_rule():
    fade, ds = 10.0, 0.05
    faded_config = IrregularityConfig(source="german-high", fade_in_m=fade, ds_m=ds)
    s, faded, dfaded = generate_channels(faded_config, 40.0)
    _, raw, draw = generate_channels(IrregularityConfig(source="german-high", ds_m=ds), 40.0)
    u = np.clip(s / fade, 0.0, 1.0)[:, None]
    ramp = 0.5 * (1.0 - np.cos(math.pi * u))
    dramp = np.where(u < 1.0, math.pi / (2.0 * fade) * np.sin(math.pi * u), 0.0)
    scale = np.abs(draw).max()
    np.testing.assert_allclose(faded, ramp * raw, rtol=0, atol=1e-15)
    np.testing.assert_allclose(dfaded, ramp * draw + dramp * raw, rtol=0, atol=1e-13 * scale)
    assert np.abs(dramp * raw).max() > 1e-3 * scale  # the ramp's own term matters here

"""The damping a body's exported matrices carry is the one the user names, in the band the
user names: each body mode's damping ratio from D (phi^T D phi / 2 w of mass-normalised
modes, an independent reading of the matrix) is the given ratio at the band's ends and
never below the reported minimum inside it."""

import numpy as np
import pytest
import scipy.linalg as la

from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.presets import en50318
from converters.reduce import damping_text, reduce_line
from solvers.body_checks import damping_checks


@pytest.mark.parametrize("band", [None, (2.0, 10.0)])
def test_rayleigh_damping_holds_at_the_band_the_user_names(tmp_path, band):
    model = build_model(generate(en50318(2)))
    body = reduce_line(model, tmp_path / "b.h5", fmax=12.0, damping=0.02, damping_band=band)
    c = body.checks
    f1, f2 = c["damping_band_hz"]
    if band is None:  # the band of interest: the line's first mode to fmax
        assert f2 == 12.0 and 0.5 < f1 < 1.5
    else:
        assert (f1, f2) == band
    D = body.rayleigh_damping(0.02, f1, f2)
    lam, phi = la.eigh(body.K, body.M)
    keep = lam > 0
    w = np.sqrt(lam[keep])
    zeta = np.einsum("ik,ij,jk->k", phi[:, keep], D, phi[:, keep]) / (2 * w)
    f = w / (2 * np.pi)
    inside = (f >= f1) & (f <= f2)
    assert inside.sum() > 3
    assert zeta[inside].min() >= c["damping_min_ratio"] * (1 - 1e-9)
    assert zeta[inside].max() <= 0.02 * (1 + 1e-9)
    # the ratio at the band's ends: the mode nearest each end, against a / 2w + b w / 2
    for fe in (f1, f2):
        k = np.argmin(np.abs(f - fe))
        expected = c["damping_alpha"] / (2 * w[k]) + c["damping_beta"] * w[k] / 2
        assert zeta[k] == pytest.approx(expected, rel=1e-9)
    assert "down to" in damping_text(c)


def test_a_bad_damping_band_is_refused():
    from catenary_io.errors import InputError

    with pytest.raises(InputError, match="band"):
        damping_checks(0.02, (10.0, 2.0))

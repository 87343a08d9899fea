"""Analytic duct profiles: the published ratio, no-slip, the mean, the plane limit."""

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from capsort.solvers.duct_profile import (
    plane_poiseuille_profile,
    rectangular_duct_mean_over_max,
    rectangular_duct_profile,
)


def _mean(width, height, n=160):
    """Gauss-Legendre mean over the cross-section (the profile is smooth inside)."""
    g, w = leggauss(n)
    u = rectangular_duct_profile(0.5 * width * g[:, None], 0.5 * height * g[None, :], width, height)
    return float((w[:, None] * w[None, :] * u).sum() / 4.0)


def test_mean_over_max_8x4():
    # DESIGN.md section 6 quotes 0.502059 (6 digits).
    assert rectangular_duct_mean_over_max(8.0, 4.0) == pytest.approx(0.502059, abs=1e-6)
    # orientation must not matter
    assert rectangular_duct_mean_over_max(4.0, 8.0) == pytest.approx(
        rectangular_duct_mean_over_max(8.0, 4.0), rel=1e-12)


def test_square_duct_ratio():
    # Square duct: u_mean/u_max = 0.4771 (Shah & London 1978, Table 48: 2.0963 = u_max/u_mean).
    assert rectangular_duct_mean_over_max(1.0, 1.0) == pytest.approx(1 / 2.0963, rel=2e-4)


@pytest.mark.parametrize("width,height", [(8.0, 4.0), (4.0, 8.0), (3.0, 1.0)])
def test_mean_velocity_and_scaling(width, height):
    # 160-point Gauss rules integrate the (analytic inside) profile to ~1e-10;
    # the series is truncated below 1e-8 relative.
    assert _mean(width, height) == pytest.approx(1.0, rel=1e-8)
    y, z = 0.3 * width, -0.2 * height
    assert rectangular_duct_profile(y, z, width, height, 2.5) == pytest.approx(
        2.5 * rectangular_duct_profile(y, z, width, height), rel=1e-14)


def test_no_slip_near_walls():
    # On and just inside the walls: |u| <= tau * (slope ~ 4 u_mean / side) + truncation.
    s = np.linspace(-4, 4, 81)
    eps = 1e-6
    u_long = rectangular_duct_profile(s, 2.0 - eps)  # near z = H/2
    u_short = rectangular_duct_profile(4.0 - eps, s / 2)  # near y = W/2
    assert np.abs(u_long).max() < 1e-5
    assert np.abs(u_short).max() < 1e-5
    assert np.all(rectangular_duct_profile(s, 2.0) == 0.0)
    assert np.all(rectangular_duct_profile(4.0, s / 2) == 0.0)


def test_satisfies_poisson_equation():
    # Laplacian of the profile is constant (-G/mu) inside: check by finite differences.
    d = 1e-3
    y, z = np.meshgrid(np.linspace(-3, 3, 7), np.linspace(-1.5, 1.5, 7))
    f = rectangular_duct_profile
    lap = (f(y + d, z) + f(y - d, z) + f(y, z + d) + f(y, z - d) - 4 * f(y, z)) / d**2
    # FD error ~ d^2 u'''' ~ 1e-6; lap spread must be at that level
    assert np.ptp(lap) < 1e-4 * np.abs(lap).mean()


def test_plane_poiseuille():
    y = np.linspace(-4, 4, 2001)
    u = plane_poiseuille_profile(y, 8.0, 1.0)
    assert u[0] == 0 and u[-1] == 0
    assert u.max() == pytest.approx(1.5)
    assert np.trapezoid(u, y) / 8.0 == pytest.approx(1.0, rel=1e-6)


def test_wide_duct_tends_to_plane_poiseuille():
    # Aspect ratio 40: at the centre plane the profile across the thin side is
    # parabolic with mean -> 1 (corrections O(height/width)).
    z = np.linspace(-0.5, 0.5, 11)
    u = rectangular_duct_profile(0.0, z, 40.0, 1.0)
    ref = plane_poiseuille_profile(z, 1.0, 1.0)
    assert np.abs(u - ref * u.max() / 1.5).max() < 1e-10
    assert u.max() / 1.5 == pytest.approx(1.0, rel=0.02)

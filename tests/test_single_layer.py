"""Single-layer potential: exact Stokes solutions for rigid bodies, spectral convergence.

Tolerances come from the convergence study in :func:`test_spectral_convergence_prolate`
(relative error of the translating prolate spheroid, aspect 2, default rotated rule):
p = 8: 5.0e-5, p = 12: 6.6e-7, p = 16: 8.4e-9, p = 20: 1.1e-10.
"""

import numpy as np
import pytest

from capsort.geometry.surface import CapsuleSurface, SphericalGrid, ellipsoid, sphere
from capsort.solvers.single_layer import SingleLayer


def _prolate_translation(p, a=2.0, b=1.0, F=1.0):
    """Surface, exact traction and exact speed of a prolate spheroid translating along z.

    The traction on a translating rigid ellipsoid is the 'charge density'
    ``F / (4 pi a b c) / sqrt(x^2/a^4 + y^2/b^4 + z^2/c^4)`` (Lamb; Kim & Karrila §3.3);
    the axial drag is ``16 pi a e^3 U / [(1 + e^2) ln((1+e)/(1-e)) - 2e]``.
    """
    s = ellipsoid(p, (b, b, a))
    X = s.grid
    g = np.sqrt((X[0] ** 2 + X[1] ** 2) / b**4 + X[2] ** 2 / a**4)
    f = np.zeros_like(X)
    f[2] = F / (4 * np.pi * b * b * a) / g
    e = np.sqrt(1 - b**2 / a**2)
    U = F * ((1 + e**2) * np.log((1 + e) / (1 - e)) - 2 * e) / (16 * np.pi * a * e**3)
    return s, f, U


@pytest.mark.parametrize("p", [8, 16])
def test_uniform_traction_is_stokes_drag(p):
    """f = F/(4 pi) on the unit sphere translates it with U = F/(6 pi) (mu = a = 1)."""
    s = sphere(p)
    F = np.array([1.0, -2.0, 0.5])
    f = np.broadcast_to(F[:, None, None] / (4 * np.pi), s.grid.shape)
    u = SingleLayer(p).on_surface(s, f)
    assert np.abs(u - F[:, None, None] / (6 * np.pi)).max() < 1e-13


def test_normal_traction_gives_zero_on_ellipsoid():
    """int S . n dA = 0 on a closed surface: a uniform pressure moves nothing."""
    p = 16
    e = ellipsoid(p, (1.3, 1.0, 0.7))
    u = SingleLayer(p).on_surface(e, 3.0 * e.normal)
    # measured 2.7e-10 at p = 16 (6e-6 at p = 8, 4e-8 at p = 12)
    assert np.abs(u).max() < 3e-9


def test_rotating_sphere():
    """Rigid rotation: the sphere exerts f = 3 mu Omega x x / a on the fluid, u = Omega x x.

    (Torque ``int x x f dA = 8 pi mu a^3 Omega``, the Stokes rotlet.)
    """
    p = 12
    s = sphere(p, radius=1.0, center=(0.2, -0.1, 0.3))
    Om = np.array([0.3, -0.5, 1.0])
    r = s.grid - np.array([0.2, -0.1, 0.3])[:, None, None]
    f = 3.0 * np.cross(Om[:, None, None], r, axis=0)
    u = SingleLayer(p).on_surface(s, f)
    assert np.abs(u - np.cross(Om[:, None, None], r, axis=0)).max() < 1e-13


def test_spectral_convergence_prolate():
    """Translating prolate spheroid (aspect 2): uniform exact velocity, error decays
    at least geometrically with p (ratio < 1/50 per 4 degrees)."""
    errs = []
    for p in (8, 12, 16):
        s, f, U = _prolate_translation(p)
        u = SingleLayer(p).on_surface(s, f)
        err = max(np.abs(u[2] - U).max(), np.abs(u[:2]).max()) / U
        errs.append(err)
    assert errs[0] < 1e-4 and errs[1] < 2e-6 and errs[2] < 3e-8, errs
    assert errs[1] < errs[0] / 50 and errs[2] < errs[1] / 50, errs


def test_finer_rotated_longitude_rule_improves_smooth_data():
    """For smooth data at fixed p the rotated longitude rule limits the accuracy."""
    p = 8
    s, f, U = _prolate_translation(p)
    e0 = np.abs(SingleLayer(p).on_surface(s, f)[2] - U).max() / U
    e1 = np.abs(SingleLayer(p, rot_phi=4 * p + 4).on_surface(s, f)[2] - U).max() / U
    assert e1 < e0 / 1000  # measured 5.0e-5 -> 2.8e-9


def _rough_surface_and_traction(p, amplitude=0.1, seed=1):
    """A sphere with a random degree-p radial perturbation and a random degree-p traction.

    Both have energy up to degree ``p``, like a deformed membrane at its
    resolution limit (the smooth test data above have decaying spectra).
    """
    rng = np.random.default_rng(seed)
    sg = SphericalGrid(p)

    def band_limited():
        return sg.synthesis(sg.analysis(rng.standard_normal((sg.ntheta, sg.nphi))))

    pert = band_limited()
    X = sphere(p).grid * (1.0 + amplitude * pert / np.abs(pert).max())
    return CapsuleSurface.from_grid(X, p), np.stack([band_limited() for _ in range(3)])


@pytest.mark.parametrize("p", [10, 16])
def test_default_rule_does_not_alias_rough_data(p):
    """The default rotated rule resolves products of degree-p fields.

    Against a converged rule ((6p+1) x (6p+6) nodes) the default's relative
    error is 1.7e-4 (p = 10) and 2.3e-4 (p = 16); the old ``p + 1`` colatitude
    nodes gave 1.4e-2 and 9.8e-3 (aliasing).  Bound 1e-3.
    """
    s, f = _rough_surface_and_traction(p)
    ref = SingleLayer(p, rot_theta=6 * p + 1, rot_phi=6 * p + 6).on_surface(s, f)
    scale = np.abs(ref).max()
    err = np.abs(SingleLayer(p).on_surface(s, f) - ref).max() / scale
    aliased = np.abs(SingleLayer(p, rot_theta=p + 1).on_surface(s, f) - ref).max() / scale
    assert err < 1e-3 < aliased, (err, aliased)


def test_off_surface_translating_sphere():
    """Outside a translating sphere u = F/(8 pi) [S(x) + (1/3)(I/r^3 - 3 x x/r^5)].

    Far points are exact to round-off; at distance 0.2 from the surface (p = 16,
    q = 32) the smooth rule still gives 3e-8; at 0.05 it degrades to 2.5e-4:
    that is the documented near-surface limit of :meth:`SingleLayer.at_points`.
    """
    p = 16
    s = sphere(p)
    F = np.array([1.0, 2.0, 0.5])
    f = np.broadcast_to(F[:, None, None] / (4 * np.pi), s.grid.shape)
    pts = np.array([[0.0, 0.0, 3.0], [2.0, 0.0, 0.0], [0.0, 1.2, 0.0], [1.05, 0.0, 0.0]])
    u = SingleLayer(p).at_points(s, f, pts)
    ue = []
    for x in pts:
        r = np.linalg.norm(x)
        R = np.outer(x, x)
        K = np.eye(3) / r + R / r**3 + (np.eye(3) / r**3 - 3 * R / r**5) / 3
        ue.append(K @ F / (8 * np.pi))
    err = np.abs(u - np.array(ue)).max(axis=1)
    assert err[:2].max() < 1e-13
    assert err[2] < 1e-7
    assert 1e-6 < err[3] < 1e-3  # near-surface degradation is real (and bounded)


def test_degree_mismatch_raises():
    with pytest.raises(ValueError):
        SingleLayer(8).on_surface(sphere(12), np.zeros((3, 13, 26)))

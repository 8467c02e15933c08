"""Thin-slab multipole diffusion of Donner & Jensen (2005), one homogeneous layer.

Reference: C. Donner, H. W. Jensen, "Light Diffusion in Multi-Layered Translucent Materials",
SIGGRAPH 2005, section 4 ("the multipole model"), built on the dipole of Jensen et al. 2001 ("A
Practical Model for Subsurface Light Transport"). The thesis (Kusternig 2009, section 3.5.3) uses
it with a leaf as a single slab.

Units: lengths in millimetres, coefficients in 1/mm. Every function takes scalars or numpy arrays
and broadcasts them against each other.

Model
-----
With reduced scattering ``sigma_s' = sigma_s (1 - g)`` (similarity relation)::

    sigma_t' = sigma_a + sigma_s'      alpha' = sigma_s' / sigma_t'      l = 1 / sigma_t'
    D = 1 / (3 sigma_t')               sigma_tr = sqrt(3 sigma_a sigma_t') = sqrt(sigma_a / D)
    Fdr(eta) = -1.4399/eta^2 + 0.7099/eta + 0.6681 + 0.0636 eta      (eta >= 1; Egan & Hilgeman fit)
    A = (1 + Fdr) / (1 - Fdr)          z_b = 2 A D   (extrapolated-boundary distance)

Light that entered the slab (after Fresnel transmission at the lit face, z = 0) is a point source of
power ``alpha'`` at depth ``l``. Both faces (z = 0 and z = d) get the extrapolated boundary
condition "fluence vanishes at distance z_b outside the face", which needs an infinite lattice of
dipoles (images mirrored in both extrapolated planes); pair i = -N..N sits at::

    z_r,i = 2 i (d + 2 z_b) + l                (positive "real" source, power +alpha')
    z_v,i = 2 i (d + 2 z_b) - l - 2 z_b        (negative "virtual" source, power -alpha')

The radiant exitance per unit entering power follows from Fick's law, E = -D grad(phi), at each face
(derivation in tests/test_multipole.py's docstring; Donner & Jensen's multipole sums)::

    R(r) = alpha'/(4 pi) sum_i [ z_r,i (1 + s d_r,i) e^(-s d_r,i) / d_r,i^3 - z_v,i (1 + s d_v,i) e^(-s d_v,i) / d_v,i^3 ]
           d_{r,v},i = sqrt(r^2 + z_{r,v},i^2)                                            s = sigma_tr
    T(r) = alpha'/(4 pi) sum_i [ (d - z_r,i)(1 + s t_r,i) e^(-s t_r,i) / t_r,i^3 - (d - z_v,i)(...) / t_v,i^3 ]
           t_{r,v},i = sqrt(r^2 + (d - z_{r,v},i)^2)      (the distance to the *far* face; using
                                                            sqrt(r^2 + z^2) here is a known bug)

``R`` and ``T`` are in 1/mm^2: exitance at radius r per unit power that entered at r = 0.

Totals (closed form)
--------------------
Each point source of signed offset ``s`` from a face contributes, integrated over that face,
``2 pi int_0^inf s (1 + k rho) e^(-k rho) / rho^3 r dr / (4 pi) = sign(s) e^(-k |s|) / 2`` (substitute
``rho dr_rho = r dr``; the integrand is ``-d/drho [e^(-k rho) / rho]``). So::

    R_d = alpha'/2 sum_i [ sign(z_r,i) e^(-s |z_r,i|) - sign(z_v,i) e^(-s |z_v,i|) ]
    T_d = alpha'/2 sum_i [ sign(d - z_r,i) e^(-s |d - z_r,i|) - sign(d - z_v,i) e^(-s |d - z_v,i|) ]

For |i| > 2 the signs are fixed and the terms are geometric in i, so :func:`multipole_rt` sums the
*infinite* lattice exactly (|i| <= 2 explicitly, the rest as geometric series). With a single pair
(i = 0) R_d is Jensen et al.'s semi-infinite ``alpha'/2 (1 + e^(-4/3 A sqrt(3(1-alpha')))) e^(-sqrt(3(1-alpha')))``.
For sigma_a -> 0 the infinite sums give ``T_d = (l + z_b)/(d + 2 z_b)``, ``R_d = 1 - T_d``: energy is
conserved in the limit, but only with *all* pairs (pair i's weight decays like
``exp(-2 |i| sigma_tr (d + 2 z_b))``), which is why the number of pairs adapts.

Pairs
-----
``pairs=None`` (the default) in the profiles picks the smallest N with
``exp(-2 N sigma_tr (d + 2 z_b)) < 1e-7`` (at least 2, at most :data:`MAX_PAIRS`): for every leaf
material of :mod:`scenes.leaf_material` (all channels, thickness up to 0.4 mm) that is N = 2, i.e.
i = -2..2, 5 dipole pairs; the totals with N = 1 already agree with the infinite-lattice closed form
to ~1e-11, with N = 0 (the semi-infinite dipole) only to ~3e-4 (tests/test_multipole.py prints the
convergence in N; a weakly absorbing slab, sigma_a = 0.01/mm, needs N = 25). An integer ``pairs=N`` forces i = -N..N.

Boundary quantities
-------------------
:func:`multipole_rt` returns the *diffuse* R_d and T_d per unit power that entered the slab.
:func:`multipole_rt_total` adds the surfaces at normal incidence for comparison with a measurement
or a path tracer: ``R = F(0) + (1 - F(0)) R_d``, ``T = (1 - F(0)) T_d`` with the dielectric Fresnel
reflectance ``F(0) = ((eta - 1)/(eta + 1))^2`` (ballistic light is part of the diffusion source in
this model, as in Donner & Jensen). The model needs ``d > l = 1 / sigma_t'``: a thinner slab puts
the real source beyond the far face and ``T_d`` turns negative (the leaf study marks such rows; the
bundled leaves' thinnest texels, 0.13-0.15 mm, lie above ``l`` <= 0.113 mm in every channel). The diffusion approximation is accurate for alpha' close to 1
and slabs many transport lengths thick; for strongly absorbing channels (red/blue in leaves) it is
a model, not a solution of the transport equation (compare :func:`reference.slab.slab_rt`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_PAIRS", "PAIR_TOL", "fdr", "boundary_A", "fresnel_dielectric", "fresnel_transmission",
           "diffusion_coefficients", "dipole_lattice", "pairs_needed", "R_profile", "T_profile",
           "T_cumulative", "multipole_rt", "multipole_rt_total", "semi_infinite_rd",
           "fit_sigma"]

MAX_PAIRS = 2000
PAIR_TOL = 1e-7
_K_EXPLICIT = 2  # |i| <= 2 summed with explicit signs in the closed form, the rest as geometric tails


def fdr(eta):
    """Diffuse Fresnel reflectance seen from inside a medium of relative index ``eta`` (Egan & Hilgeman
    polynomial fit, as used by Jensen et al. 2001 and Donner & Jensen 2005)."""
    eta = np.asarray(eta, dtype=np.float64)
    hi = -1.4399 / eta ** 2 + 0.7099 / eta + 0.6681 + 0.0636 * eta
    lo = -0.4399 + 0.7099 / eta - 0.3319 / eta ** 2 + 0.0636 / eta ** 3
    return np.where(eta >= 1.0, hi, lo)


def boundary_A(eta):
    """``A = (1 + Fdr) / (1 - Fdr)``: the internal-reflection factor of the extrapolated boundary."""
    f = fdr(eta)
    return (1.0 + f) / (1.0 - f)


def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance ``(r_s^2 + r_p^2) / 2`` for light arriving from outside (index 1)
    onto a medium of relative index ``eta`` (pbrt-v4's ``FrDielectric``; Born & Wolf 1999, section
    1.5.2), ``cos_i`` the cosine to the normal (clamped to [0, 1]); 1 under total internal reflection
    (``eta < 1``). The one home of the dielectric Fresnel term: the multipole boundary, the real-time
    Cook-Torrance (:mod:`realtime.leaf_shading`) and the HL2 bake use it. Float32 input stays float32
    (the bake's inner loop), anything else is computed in float64."""
    c = np.asarray(cos_i)
    dtype = np.float32 if c.dtype == np.float32 else np.float64
    c = np.clip(c.astype(dtype, copy=False), 0.0, 1.0)
    eta = np.asarray(eta, dtype=dtype)
    sin2_t = (1.0 - c * c) / (eta * eta)
    cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, 1.0))
    rs = (c - eta * cos_t) / (c + eta * cos_t)
    rp = (eta * c - cos_t) / (eta * c + cos_t)
    return np.where(sin2_t >= 1.0, dtype(1.0), dtype(0.5) * (rs * rs + rp * rp))


def fresnel_transmission(cos_i, eta):
    """``1 - fresnel_dielectric``: the fraction of incident power that enters the medium."""
    return 1.0 - fresnel_dielectric(cos_i, eta)


def diffusion_coefficients(sigma_a, sigma_s, g=0.0):
    """``(sigma_t', alpha', sigma_tr, D, l)`` for the given coefficients (1/mm, 1/mm, -, mm, mm)."""
    sa = np.asarray(sigma_a, dtype=np.float64)
    ssp = np.asarray(sigma_s, dtype=np.float64) * (1.0 - np.asarray(g, dtype=np.float64))
    stp = sa + ssp
    if np.any(stp <= 0.0):
        raise ValueError("sigma_a + sigma_s (1 - g) must be positive")
    alpha = ssp / stp
    D = 1.0 / (3.0 * stp)
    sigma_tr = np.sqrt(3.0 * sa * stp)
    return stp, alpha, sigma_tr, D, 1.0 / stp


def _slab(sigma_a, sigma_s, thickness_mm, ior, g):
    stp, alpha, s, D, l = diffusion_coefficients(sigma_a, sigma_s, g)
    d = np.asarray(thickness_mm, dtype=np.float64)
    if np.any(d <= 0.0):
        raise ValueError("thickness_mm must be positive")
    zb = 2.0 * boundary_A(ior) * D
    alpha, s, l, d, zb = np.broadcast_arrays(alpha, s, l, d, zb)
    return alpha, s, l, d, zb


def pairs_needed(sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, tol=PAIR_TOL) -> int:
    """Smallest N (i = -N..N) with ``exp(-2 N sigma_tr (d + 2 z_b)) < tol`` over all broadcast inputs."""
    _, s, _, d, zb = _slab(sigma_a, sigma_s, thickness_mm, ior, g)
    rate = 2.0 * s * (d + 2.0 * zb)
    with np.errstate(divide="ignore"):
        n = np.where(rate > 0, np.ceil(math.log(1.0 / tol) / np.where(rate > 0, rate, 1.0)), MAX_PAIRS)
    return int(np.clip(np.max(n), _K_EXPLICIT, MAX_PAIRS))


def dipole_lattice(sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """``(z_r, z_v)``: source depths of pairs i = -N..N, shape ``broadcast_shape + (2N + 1,)``."""
    n = pairs_needed(sigma_a, sigma_s, thickness_mm, ior, g) if pairs is None else int(pairs)
    if n < 0:
        raise ValueError("pairs must be >= 0")
    _, _, l, d, zb = _slab(sigma_a, sigma_s, thickness_mm, ior, g)
    i = np.arange(-n, n + 1, dtype=np.float64)
    period = 2.0 * (d + 2.0 * zb)[..., None] * i
    return period + l[..., None], period - l[..., None] - 2.0 * zb[..., None]


def _exitance(r, offsets, s):
    """sum over sources of offset*(1 + s rho) e^(-s rho) / rho^3, rho = sqrt(r^2 + offset^2)."""
    rho = np.sqrt(r[..., None] ** 2 + offsets ** 2)
    return np.sum(offsets * (1.0 + s[..., None] * rho) * np.exp(-s[..., None] * rho) / rho ** 3, axis=-1)


def _profile(which, r, sigma_a, sigma_s, thickness_mm, ior, g, pairs):
    r = np.asarray(r, dtype=np.float64)
    alpha, s, l, d, zb = _slab(sigma_a, sigma_s, thickness_mm, ior, g)
    z_r, z_v = dipole_lattice(sigma_a, sigma_s, thickness_mm, ior, g, pairs=pairs)
    shape = np.broadcast_shapes(r.shape, alpha.shape)
    rb = np.broadcast_to(r, shape)
    ex = lambda a: np.broadcast_to(a, shape)  # noqa: E731
    exn = lambda a: np.broadcast_to(a, shape + a.shape[-1:])  # noqa: E731
    if which == "R":
        o_r, o_v = exn(z_r), exn(z_v)
    else:
        o_r, o_v = exn(d[..., None] - z_r), exn(d[..., None] - z_v)
    val = _exitance(rb, o_r, ex(s)) - _exitance(rb, o_v, ex(s))
    return ex(alpha) / (4.0 * np.pi) * val


def R_profile(r, sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """Diffuse reflectance profile R(r) in 1/mm^2 (exitance on the lit face per unit entering power)."""
    return _profile("R", r, sigma_a, sigma_s, thickness_mm, ior, g, pairs)


def T_profile(r, sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """Diffuse transmittance profile T(r) in 1/mm^2 (exitance on the far face per unit entering power)."""
    return _profile("T", r, sigma_a, sigma_s, thickness_mm, ior, g, pairs)


def T_cumulative(radius, sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """Transmitted fraction (per entering power) that exits within ``radius`` mm of the entry point:
    ``int_0^radius T(r) 2 pi r dr`` (closed form per source of the finite dipole lattice)."""
    radius = np.asarray(radius, dtype=np.float64)
    alpha, s, l, d, zb = _slab(sigma_a, sigma_s, thickness_mm, ior, g)
    z_r, z_v = dipole_lattice(sigma_a, sigma_s, thickness_mm, ior, g, pairs=pairs)
    z_r, z_v = d[..., None] - z_r, d[..., None] - z_v   # depths below the far (exit) face

    def part(o):
        a = np.abs(o)
        rho = np.sqrt(radius[..., None] ** 2 + o * o)
        with np.errstate(invalid="ignore", divide="ignore"):
            inner = np.sign(o) * np.exp(-s[..., None] * a) - o * np.exp(-s[..., None] * rho) / rho
        return np.sum(np.nan_to_num(inner), axis=-1)

    return 0.5 * alpha * (part(z_r) - part(z_v))


def _signed_exp(o, s):
    return np.sign(o) * np.exp(-s * np.abs(o))


def _tail(length, s, period):
    """``sinh(s length) * sum_{k >= K+1} exp(-s k period)`` for the geometric tails of the lattice,
    stable for s -> 0 (limit length / period) and for large s (no overflow). ``period = 2(d + 2 z_b)``."""
    k1 = _K_EXPLICIT + 1
    safe = np.where(s > 0, s, 1.0)
    x = safe * length
    c = safe * period * k1
    # sinh(x) e^(-c) / (1 - e^(-s P)) = 0.5 e^(x - c) (1 - e^(-2x)) / (1 - e^(-s P))
    val = 0.5 * np.exp(x - c) * (-np.expm1(-2.0 * x)) / (-np.expm1(-safe * period))
    return np.where(s > 0, val, length / period)


def multipole_rt(sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """Total diffuse reflectance and transmittance ``(R_d, T_d)`` of a homogeneous slab, per unit
    power entering it at normal incidence, in the multipole model (closed form, see the module
    docstring). ``pairs=None``: the infinite lattice, summed exactly; ``pairs=N``: i = -N..N only.

    ``sigma_a``, ``sigma_s`` in 1/mm, ``thickness_mm`` in mm, ``ior`` the slab's index relative to the
    surroundings (same on both faces), ``g`` the HG anisotropy (only ``sigma_s (1 - g)`` enters).
    """
    alpha, s, l, d, zb = _slab(sigma_a, sigma_s, thickness_mm, ior, g)
    if pairs is not None:
        z_r, z_v = dipole_lattice(sigma_a, sigma_s, thickness_mm, ior, g, pairs=pairs)
        sn = s[..., None]
        R = np.sum(_signed_exp(z_r, sn) - _signed_exp(z_v, sn), axis=-1)
        T = np.sum(_signed_exp(d[..., None] - z_r, sn) - _signed_exp(d[..., None] - z_v, sn), axis=-1)
        return 0.5 * alpha * R, 0.5 * alpha * T
    z_r, z_v = dipole_lattice(sigma_a, sigma_s, thickness_mm, ior, g, pairs=_K_EXPLICIT)
    sn = s[..., None]
    R = np.sum(_signed_exp(z_r, sn) - _signed_exp(z_v, sn), axis=-1)
    T = np.sum(_signed_exp(d[..., None] - z_r, sn) - _signed_exp(d[..., None] - z_v, sn), axis=-1)
    period = 2.0 * (d + 2.0 * zb)
    # |i| > K: R tails = -2 G [sinh(s l) + sinh(s (l + 2 z_b))], T tails = 2 G [sinh(s (d + l + 2 z_b)) - sinh(s (d - l))]
    R = R - 2.0 * (_tail(l, s, period) + _tail(l + 2.0 * zb, s, period))
    T = T + 2.0 * (_tail(d + l + 2.0 * zb, s, period) - _tail(d - l, s, period))
    return 0.5 * alpha * R, 0.5 * alpha * T


def multipole_rt_total(sigma_a, sigma_s, thickness_mm, ior, g=0.0, *, pairs=None):
    """``(R, T)`` including the surfaces, for light arriving at normal incidence from outside:
    ``R = F0 + (1 - F0) R_d``, ``T = (1 - F0) T_d``, ``F0 = ((ior - 1)/(ior + 1))^2``. Comparable with a
    measured (or path-traced, :func:`reference.slab.slab_rt`) total hemispherical R and T."""
    Rd, Td = multipole_rt(sigma_a, sigma_s, thickness_mm, ior, g, pairs=pairs)
    f0 = fresnel_dielectric(1.0, ior)
    return f0 + (1.0 - f0) * Rd, (1.0 - f0) * Td


def semi_infinite_rd(sigma_a, sigma_s, ior, g=0.0):
    """Jensen et al. 2001 closed form of the semi-infinite dipole's total diffuse reflectance."""
    _, alpha, _, _, _ = diffusion_coefficients(sigma_a, sigma_s, g)
    A = boundary_A(ior)
    q = np.sqrt(3.0 * (1.0 - alpha))
    return 0.5 * alpha * (1.0 + np.exp(-4.0 / 3.0 * A * q)) * np.exp(-q)


def fit_sigma(R_target: float, T_target: float, thickness_mm: float, ior: float, g: float = 0.0, *,
              total: bool = True, x0=(1.0, 10.0)) -> tuple[float, float]:
    """``(sigma_a, sigma_s)`` in 1/mm such that the multipole slab of ``thickness_mm`` gives the target
    ``(R, T)`` at normal incidence: with surfaces (:func:`multipole_rt_total`) when ``total`` is true,
    else the diffuse ``(R_d, T_d)``. Solved in log space with scipy's least squares; raises
    ``ValueError`` when the model cannot reach the target (residual above 1e-6)."""
    from scipy.optimize import least_squares

    fn = multipole_rt_total if total else multipole_rt

    def residual(p):
        sa, ss = np.exp(p)
        R, T = fn(sa, ss, thickness_mm, ior, g)
        return [float(R) - R_target, float(T) - T_target]

    sol = least_squares(residual, np.log(np.asarray(x0, dtype=np.float64)), xtol=1e-14, ftol=1e-14, gtol=1e-14,
                        max_nfev=2000)
    if np.max(np.abs(sol.fun)) > 1e-6:
        raise ValueError(f"multipole slab cannot reach R = {R_target}, T = {T_target} at d = {thickness_mm} mm, "
                         f"ior = {ior} (residual {sol.fun})")
    sa, ss = np.exp(sol.x)
    return float(sa), float(ss)

"""``canopy_leaf_diffuse``: a two-sided leaf that reflects and transmits diffusely, optionally with a rough
dielectric specular layer on its front (Mitsuba 3 plugin).

Model
-----
The diffuse part is the *Lambertian reflection + Lambertian translucency* leaf model of Kusternig
(2009), "Real-Time Rendering of Dynamic Vegetation", section 3.3 -- the real-time renderer's Lambertian
leaf shader (``leaf_lambert.frag.glsl``) reproduces it. Mitsuba 3 ships no diffuse-transmission BSDF,
hence this plugin. In the local shading frame (``z`` = shading normal = the leaf's front)::

    f(wi, wo) = R_f / pi   if cos(theta_i) > 0 and cos(theta_o) > 0    (front: diffuse reflection)
    f(wi, wo) = R_b / pi   if cos(theta_i) < 0 and cos(theta_o) < 0    (back: diffuse reflection)
    f(wi, wo) = T / pi     if cos(theta_i) * cos(theta_o) < 0          (diffuse transmission)

plus, on the front only (both directions above the leaf), the Cook-Torrance lobe of the thesis leaf
shader (section 3.3.3; ``realtime/lib/cook_torrance.glsl`` and :mod:`realtime.leaf_shading`, term for
term)::

    f_s(wi, wo) = D(h) F(wi.h; eta) G / (4 cos(theta_i) cos(theta_o)),   h = normalize(wi + wo)

with ``D`` Beckmann of RMS slope ``alpha`` (``exp(-tan^2 theta_h / alpha^2) / (pi alpha^2 cos^4 theta_h)``,
the thesis's ``m``), ``F`` the unpolarised dielectric Fresnel reflectance for the relative index
``eta = int_ior / ext_ior`` and ``G = min(1, 2 h_z cos_o / (wi.h), 2 h_z cos_i / (wi.h))``
(Cook & Torrance's V-cavity masking, as the real-time shader uses; not Smith's). As in the real-time
shader, the diffuse terms are *not* reduced by the Fresnel reflection: the albedo map is the leaf's
measured diffuse reflectance, the specular layer comes on top of it.

Parameters: ``reflectance`` ``R_f`` (default 0.5), ``back_reflectance`` ``R_b`` (default: the same
texture as ``reflectance``), ``transmittance`` ``T`` (default 0.0), linear-RGB textures evaluated at the
surface interaction; ``alpha`` (float, default 0.3), ``int_ior`` / ``ext_ior`` (floats, default 1.0
each). With ``eta = 1`` (the default) ``F = 0`` and the specular lobe is left out altogether (two
components, the Lambertian leaf). ``f`` is in 1/sr and reciprocal (every term is symmetric in wi
and wo).

Energy: the directional albedo for light from the front is ``R_f + T + A_s(theta_i)`` with
``A_s(theta) = int f_s cos(theta_o) d omega_o`` the specular albedo (about 0.04 at normal incidence,
rising to 0.52 at grazing incidence for alpha = 0.2 and eta = 1.48; tests/test_bsdf_leaf_diffuse.py
tabulates it), from the back ``R_b + T``. The BSDF conserves energy when ``R + T + max A_s <= 1``;
the bundled leaf texture sets have ``R + T <= 0.38`` on every texel, well inside.

Mitsuba conventions: ``eval`` returns ``f * |cos(theta_o)|``; ``pdf`` is the solid-angle density of
``sample``; ``sample`` returns ``(BSDFSample3f, f * |cos(theta_o)| / pdf)``.

Sampling: one lobe is chosen per sample with probabilities ``p_s``, ``p_r``, ``p_t`` proportional to
the lobes' albedo estimates ``F(|cos theta_i|)`` (specular, only for wi on the front), ``lum(R)`` of
wi's side and ``lum(T)`` (``lum`` = Rec. 709 luminance, :func:`mitsuba.luminance`; without specular
and with ``lum(R) + lum(T) = 0``: ``p_r = p_t = 1/2``, as :func:`reflect_probability`); then a
Beckmann normal ``h`` with density ``D(h) cos(theta_h)`` and ``wo = reflect(wi, h)`` (density
``D h_z / (4 wi.h)``; a ``wo`` below the leaf is discarded), or a cosine-weighted direction on wi's
side (reflection) or the other side (transmission). ``pdf`` is the mixture
``p_s pdf_s + p_r cos/pi [same side] + p_t cos/pi [other side]`` and the sample weight is the full
``f |cos| / pdf`` (the specular and diffuse reflection lobes overlap). If a :class:`mitsuba.BSDFContext`
disables lobes, the probabilities are renormalised over the enabled ones. Components: 0 = diffuse
reflection, 1 = diffuse transmission, 2 = glossy reflection (front side; only with ``eta != 1``).

Mitsuba Python API notes (3.9.1): ``Properties.get_texture(name, default)`` turns an absent key
or a float into a uniform texture and a nested ``{"type": "rgb", ...}`` into an ``srgb`` texture;
``BSDFFlags``/``ParamFlags``/``MicrofacetType`` live in ``mitsuba`` itself, not in the variant modules; the Python
trampoline lets ``eval_pdf`` and ``eval_diffuse_reflectance`` be overridden, and the ``path``
integrator calls ``sample`` and ``eval_pdf`` (not ``eval``/``pdf``) on this plugin.

Variants
--------
Mitsuba's ``BSDF`` base class, arrays and helpers differ per variant, so the class is built once per
variant by :func:`leaf_diffuse_class`. The code is written Dr.Jit-style and is tested vectorised on
``llvm_ad_rgb`` and on ``scalar_rgb``; ``cuda_ad_rgb`` uses the same code paths but is untested here. ``LeafDiffuseBSDF`` as a module
attribute is the class for the *currently set* variant.

References
----------
- C. Kusternig, "Real-Time Rendering of Dynamic Vegetation", thesis, 2009, sections 3.3 (Lambertian
  reflection + Lambertian translucency: the Lambertian leaf shader) and 3.3.3 (Cook-Torrance
  specular reflection of the leaf's front, after Bousquet et al. 2005).
- R. L. Cook, K. E. Torrance, "A Reflectance Model for Computer Graphics", ACM TOG 1(1), 1982 (D, F, G).
- B. Walter et al., "Microfacet Models for Refraction through Rough Surfaces", EGSR 2007 (sampling the
  Beckmann normal distribution, the reflection Jacobian 1 / (4 wo.h)).
- Mitsuba 3 documentation, "Custom Python plugin" (``mi.BSDF`` subclassing, ``m_components`` /
  ``m_flags``, ``mi.register_bsdf``), https://mitsuba.readthedocs.io/en/stable/src/others/custom_plugin.html
- Mitsuba 3 API reference, ``mitsuba.BSDF`` / ``mitsuba.BSDFSample3f`` / ``mitsuba.BSDFContext`` /
  ``mitsuba.MicrofacetDistribution``, https://mitsuba.readthedocs.io/en/stable/src/api_reference.html
- Mitsuba 3 source, ``src/bsdfs/diffuse.cpp`` and ``roughplastic.cpp`` (the structure this follows).
"""

from __future__ import annotations

import importlib
from typing import Any

import drjit as dr
import mitsuba as mi

__all__ = ["PLUGIN_NAME", "leaf_diffuse_class", "reflect_probability"]

PLUGIN_NAME = "canopy_leaf_diffuse"

_classes: dict[str, type] = {}


def reflect_probability(lum_r: Any, lum_t: Any) -> Any:
    """Probability of sampling the reflection lobe: ``lum_r / (lum_r + lum_t)``, 0.5 if both are 0."""
    total = lum_r + lum_t
    return dr.select(total > 0, lum_r / dr.select(total > 0, total, 1.0), 0.5)


def leaf_diffuse_class(variant: str | None = None) -> type:
    """The ``LeafDiffuseBSDF`` class (a subclass of ``mi.BSDF``) for ``variant`` (default: current)."""
    variant = variant or mi.variant()
    if variant is None:
        raise RuntimeError("leaf_diffuse_class: no Mitsuba variant is set (call mi.set_variant first)")
    cls = _classes.get(variant)
    if cls is None:
        cls = _classes[variant] = _build_class(variant)
    return cls


def _build_class(variant: str) -> type:
    m = importlib.import_module(f"mitsuba.{variant}")
    F = mi.BSDFFlags  # variant-independent (lives in mitsuba itself)
    reflection_flags = F.DiffuseReflection | F.FrontSide | F.BackSide
    transmission_flags = F.DiffuseTransmission | F.FrontSide | F.BackSide
    glossy_flags = F.GlossyReflection | F.FrontSide
    rgb = "rgb" in variant

    def negate(b: Any) -> Any:  # logical not of a mask: a Dr.Jit Bool array, or a Python bool on scalar variants
        return (not b) if isinstance(b, bool) else ~b

    def lum(value: Any, si: Any) -> Any:
        if rgb:
            return m.luminance(value)
        if "spectral" in variant:
            return m.luminance(value, si.wavelengths)
        return dr.mean(value)  # mono: one channel

    class LeafDiffuseBSDF(m.BSDF):
        """Two-sided Lambertian reflection + Lambertian transmission, optional front Cook-Torrance lobe
        (see the module docstring)."""

        def __init__(self, props: Any) -> None:
            m.BSDF.__init__(self, props)
            self.m_reflectance = props.get_texture("reflectance", 0.5)
            self.m_back_reflectance = (props.get_texture("back_reflectance") if "back_reflectance" in props
                                       else self.m_reflectance)
            self.m_transmittance = props.get_texture("transmittance", 0.0)
            self.m_alpha = float(props.get("alpha", 0.3))
            self.m_eta = float(props.get("int_ior", 1.0)) / float(props.get("ext_ior", 1.0))
            if not self.m_alpha > 0.0:
                raise ValueError(f"canopy_leaf_diffuse: alpha = {self.m_alpha} must be > 0")
            if not self.m_eta > 0.0:
                raise ValueError(f"canopy_leaf_diffuse: int_ior / ext_ior = {self.m_eta} must be > 0")
            self.m_specular = self.m_eta != 1.0
            self.m_distr = m.MicrofacetDistribution(mi.MicrofacetType.Beckmann, self.m_alpha, False)
            self.m_components = [reflection_flags, transmission_flags] + ([glossy_flags] if self.m_specular else [])
            self.m_flags = reflection_flags | transmission_flags | (glossy_flags if self.m_specular else F.Empty)

        # -- helpers ------------------------------------------------------------------------------
        def _lobes(self, ctx: Any) -> tuple[bool, bool, bool]:
            return (ctx.is_enabled(F.DiffuseReflection, 0), ctx.is_enabled(F.DiffuseTransmission, 1),
                    self.m_specular and ctx.is_enabled(F.GlossyReflection, 2))

        def _albedos(self, si: Any, cos_i: Any, active: Any) -> tuple[Any, Any]:
            """(reflectance of wi's side, transmittance)."""
            front = self.m_reflectance.eval(si, active)
            if self.m_back_reflectance is self.m_reflectance:
                r = front
            else:
                r = dr.select(cos_i >= 0, front, self.m_back_reflectance.eval(si, active))
            return r, self.m_transmittance.eval(si, active)

        def _probs(self, ctx: Any, si: Any, cos_i: Any, r: Any, t: Any) -> tuple[Any, Any, Any]:
            """Lobe probabilities (specular, diffuse reflection, diffuse transmission)."""
            has_r, has_t, has_s = self._lobes(ctx)
            if has_r and not has_t:
                p_r = m.Float(1.0)
            elif has_t and not has_r:
                p_r = m.Float(0.0)
            else:
                p_r = reflect_probability(lum(r, si), lum(t, si))
            if not has_s:
                return m.Float(0.0), p_r, 1.0 - p_r
            w_s = dr.select(cos_i > 0, m.fresnel(dr.abs(cos_i), self.m_eta)[0], 0.0)
            if not (has_r or has_t):
                return dr.select(cos_i > 0, 1.0, 0.0), m.Float(0.0), m.Float(0.0)
            w_d = (lum(r, si) if has_r else 0.0) + (lum(t, si) if has_t else 0.0)
            total = w_s + w_d
            p_s = dr.select(total > 0, w_s / dr.select(total > 0, total, 1.0), 0.0)
            return p_s, (1.0 - p_s) * p_r, (1.0 - p_s) * (1.0 - p_r)

        def _specular(self, si: Any, wo: Any, cos_i: Any, cos_o: Any) -> tuple[Any, Any]:
            """(D F G / (4 cos_i) = f_s cos_o, sampling density of wo) for wi, wo on the front; 0 elsewhere."""
            valid = (cos_i > 0) & (cos_o > 0)
            h = dr.normalize(si.wi + wo)
            hz = dr.maximum(m.Frame3f.cos_theta(h), 1e-6)
            vh = dr.maximum(dr.dot(si.wi, h), 1e-6)
            d = self.m_distr.eval(h)
            fres = m.fresnel(vh, self.m_eta)[0]
            g = dr.minimum(1.0, dr.minimum(2.0 * hz * cos_o / vh, 2.0 * hz * cos_i / vh))
            value = d * fres * g / (4.0 * dr.select(valid, cos_i, 1.0))
            pdf = d * hz / (4.0 * vh)
            return dr.select(valid, value, 0.0), dr.select(valid, pdf, 0.0)

        def _eval_pdf(self, ctx: Any, si: Any, wo: Any, active: Any) -> tuple[Any, Any]:
            has_r, has_t, has_s = self._lobes(ctx)
            if not (has_r or has_t or has_s):
                return m.Spectrum(0.0), m.Float(0.0)
            cos_i = m.Frame3f.cos_theta(si.wi)
            cos_o = m.Frame3f.cos_theta(wo)
            prod = cos_i * cos_o
            same, opposite = prod > 0, prod < 0
            if not has_r:
                same = m.Bool(False)
            if not has_t:
                opposite = m.Bool(False)
            r, t = self._albedos(si, cos_i, active)
            p_s, p_r, p_t = self._probs(ctx, si, cos_i, r, t)
            abs_cos_o = dr.abs(cos_o)
            value = (dr.select(same, r, 0.0) + dr.select(opposite, t, 0.0)) * (dr.inv_pi * abs_cos_o)
            pdf = (dr.select(same, p_r, 0.0) + dr.select(opposite, p_t, 0.0)) * (dr.inv_pi * abs_cos_o)
            if has_s:
                spec, spec_pdf = self._specular(si, wo, cos_i, cos_o)
                value = value + spec
                pdf = pdf + p_s * spec_pdf
            return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

        # -- mi.BSDF interface --------------------------------------------------------------------
        def sample(self, ctx: Any, si: Any, sample1: Any, sample2: Any, active: Any = True) -> tuple[Any, Any]:
            bs = dr.zeros(m.BSDFSample3f)
            has_r, has_t, has_s = self._lobes(ctx)
            if not (has_r or has_t or has_s):
                return bs, m.Spectrum(0.0)
            cos_i = m.Frame3f.cos_theta(si.wi)
            active = active & (cos_i != 0)
            r, t = self._albedos(si, cos_i, active)
            p_s, p_r, p_t = self._probs(ctx, si, cos_i, r, t)
            glossy = sample1 < p_s
            reflect = negate(glossy) & (sample1 < p_s + p_r)
            local = m.warp.square_to_cosine_hemisphere(sample2)  # upper hemisphere, z >= 0
            # Reflection stays on the side of wi; transmission goes to the other side.
            z = dr.mulsign(local.z, cos_i)
            z = dr.select(reflect, z, -z)
            wo = m.Vector3f(local.x, local.y, z)
            if has_s:
                h, _ = self.m_distr.sample(si.wi, sample2)
                wo = dr.select(glossy, m.reflect(si.wi, h), wo)
                active = active & (negate(glossy) | (m.Frame3f.cos_theta(wo) > 0))   # below the leaf: discarded
            value, pdf = self._eval_pdf(ctx, si, wo, active)
            active = active & (pdf > 0)
            bs.wo = wo
            bs.pdf = dr.select(active, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_type = dr.select(glossy, m.UInt32(+F.GlossyReflection),
                                        dr.select(reflect, m.UInt32(+F.DiffuseReflection),
                                                  m.UInt32(+F.DiffuseTransmission)))
            bs.sampled_component = dr.select(glossy, m.UInt32(2), dr.select(reflect, m.UInt32(0), m.UInt32(1)))
            # weight = f |cos_o| / pdf of the mixture (the glossy and diffuse reflection lobes overlap);
            # without the specular lobe this is albedo / p_lobe exactly
            weight = value / dr.select(pdf > 0, pdf, 1.0)
            return bs, dr.select(active, weight, 0.0)

        def eval(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            return self._eval_pdf(ctx, si, wo, active)[0]

        def pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            return self._eval_pdf(ctx, si, wo, active)[1]

        def eval_pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> tuple[Any, Any]:
            return self._eval_pdf(ctx, si, wo, active)

        def eval_diffuse_reflectance(self, si: Any, active: Any = True) -> Any:
            return self.m_reflectance.eval(si, active)

        def traverse(self, callback: Any) -> None:
            callback.put("reflectance", self.m_reflectance, mi.ParamFlags.Differentiable)
            if self.m_back_reflectance is not self.m_reflectance:
                callback.put("back_reflectance", self.m_back_reflectance, mi.ParamFlags.Differentiable)
            callback.put("transmittance", self.m_transmittance, mi.ParamFlags.Differentiable)

        def parameters_changed(self, keys: Any = None) -> None:
            pass

        def to_string(self) -> str:
            spec = f",\n  alpha = {self.m_alpha},\n  eta = {self.m_eta}" if self.m_specular else ""
            return (f"LeafDiffuseBSDF[\n  reflectance = {self.m_reflectance},\n"
                    f"  transmittance = {self.m_transmittance}{spec}\n]")

    LeafDiffuseBSDF.__qualname__ = LeafDiffuseBSDF.__name__ = "LeafDiffuseBSDF"
    LeafDiffuseBSDF.variant = variant
    return LeafDiffuseBSDF


def __getattr__(name: str) -> Any:
    # ``leaf_diffuse.LeafDiffuseBSDF`` -> the class for the currently set variant.
    if name == "LeafDiffuseBSDF":
        return leaf_diffuse_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

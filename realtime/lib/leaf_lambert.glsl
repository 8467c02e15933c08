// The Lambertian leaf model: Lambertian reflection on the lit side plus Lambertian translucency
// seen from the unlit side (Kusternig 2009, section 3.3: direct sunlight reflected and transmitted;
// the thesis's full model, leaf_hl2.frag.glsl, adds Cook-Torrance, normal mapping and the HL2
// translucency map, and shares the Lambert terms and the sky term below).
//
// R, T: diffuse reflectance and transmittance (albedo and translucency maps), linear RGB.
// n_view: unit normal turned towards the viewer; l: unit direction towards the sun.
// E_sun: sun irradiance on a surface perpendicular to it (W m^-2), shadowing applied.
// E_view, E_back: sky irradiance on the viewer's side and on the far side (lib/sky.glsl); the leaf
// reflects the first and transmits the second. For a constant full-sphere sky both are pi L, so the
// sky term is exactly (R + T) L for an unoccluded leaf.
#include "constants.glsl"
#include "ambient.glsl"

// R/pi E max(cos, 0): Lambertian reflection of irradiance E arriving at cos_theta to the shading normal
vec3 lambert_reflected(vec3 R, float cos_theta, vec3 E) { return R * INV_PI * E * max(cos_theta, 0.0); }

// T/pi E |cos|: Lambertian translucency (thesis Fig. 3.10), light arriving on the other side
vec3 lambert_transmitted(vec3 T, float cos_theta, vec3 E) { return T * INV_PI * E * abs(cos_theta); }

// the sky term: the viewed side reflects E_view, the leaf transmits E_back from the far side
vec3 leaf_sky_radiance(vec3 R, vec3 T, vec3 E_view, vec3 E_back) { return INV_PI * (R * E_view + T * E_back); }

// the AO-scaled sky irradiance on the viewed side (normal n_view) and on the far side (lib/ambient.glsl)
void leaf_sky_irradiance(vec3 n_view, bool front, vec3 ao_front, vec3 ao_back, vec3 sun_irradiance,
                         out vec3 E_view, out vec3 E_back)
{
    E_view = ambient_irradiance(n_view, front ? ao_front : ao_back, sun_irradiance);
    E_back = ambient_irradiance(-n_view, front ? ao_back : ao_front, sun_irradiance);
}

vec3 leaf_lambert_radiance(vec3 R, vec3 T, vec3 n_view, vec3 l, vec3 E_sun, vec3 E_view, vec3 E_back)
{
    float c = dot(n_view, l);                // sun on the viewer's side: reflection, else transmission
    vec3 direct = c > 0.0 ? lambert_reflected(R, c, E_sun) : lambert_transmitted(T, c, E_sun);
    return direct + leaf_sky_radiance(R, T, E_view, E_back);
}

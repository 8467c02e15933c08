// Lambertian bark (Kusternig 2009, section 3.3): the diffuse reflection of the sun and of the sky
// irradiance E_sky on the surface (lib/sky.glsl, already scaled by the per-vertex AO of section 3.4),
//   L = albedo / pi * (E_sun max(n.l, 0) + E_sky).
// n is the shading normal (normal-mapped or geometric). The caller zeroes E_sun where the sun lies
// behind the geometric surface.
#include "constants.glsl"

vec3 bark_lambert_radiance(vec3 albedo, vec3 n, vec3 l, vec3 E_sun, vec3 E_sky)
{
    return albedo * INV_PI * (E_sun * max(dot(n, l), 0.0) + E_sky);
}

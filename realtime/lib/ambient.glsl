// The ambient term of the leaf and bark shaders (Kusternig 2009, section 3.4; realtime/params.py):
//   E_amb(n) = AO^k (s_sky E_sky(n) + k_ind E_sun),
// the sky irradiance on a surface with normal n (lib/sky.glsl) scaled by the sky-term scale s_sky and
// by the baked translucent multi-bounce AO raised to the strength k, plus the indirect sun: sunlight
// scattered onward by the crown, modelled as a second diffuse source of radiance k_ind E_sun / pi
// (E_sun: the sun's unshadowed irradiance on a perpendicular surface) occluded and tinted by the same
// AO. The indirect term is Canopy's extension, not the thesis's (its AO carries sky light only).
// The defaults (k = 1, s_sky = 1, k_ind = 0) give the thesis's term E_sky(n) AO.
#include "sky.glsl"

uniform float u_ao_strength = 1.0;      // ShadingParams.ao_strength
uniform float u_sky_scale = 1.0;        // ShadingParams.sky_scale
uniform float u_indirect_sun = 0.0;     // ShadingParams.indirect_sun

vec3 ambient_irradiance(vec3 n, vec3 ao, vec3 sun_irradiance)
{
    vec3 a = pow(max(ao, vec3(1e-6)), vec3(u_ao_strength));
    return a * (u_sky_scale * sky_irradiance(n) + u_indirect_sun * sun_irradiance);
}

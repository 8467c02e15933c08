// The Preetham sky in the leaf's Cook-Torrance term (realtime/bake/sky_specular.py; its NumPy twin is
// realtime.bake.sky_specular.sky_specular, used by realtime/leaf_shading.py):
//   L_spec,sky = E(n.v) P(reflect(-v, n)),
// P: the sky prefiltered with the leaf's Beckmann lobe, a lat-long image in the layout of
// scenes.sky.envmap_directions (column i at u = (i + 0.5) / W, periodic; row j at polar angle
// pi j / (H - 1) from +Y, row 0 uploaded first); E: the Cook-Torrance directional albedo at
// mu_v = (i + 0.5) / 32, interpolated linearly and clamped at the ends.
#include "constants.glsl"

uniform sampler2D u_sky_specular;           // the prefiltered sky (unit 19), bilinear, repeat in u
uniform float u_spec_albedo[32];            // E(mu_v)
uniform int u_sky_specular_enabled = 0;

vec3 sky_specular(vec3 n, vec3 v)
{
    float nv = dot(n, v);
    if (u_sky_specular_enabled == 0 || nv <= 0.0)
        return vec3(0.0);
    vec3 r = 2.0 * nv * n - v;
    float u = atan(r.x, -r.z) / (2.0 * PI);
    u = u - floor(u);
    ivec2 size = textureSize(u_sky_specular, 0);
    float polar = acos(clamp(r.y, -1.0, 1.0)) / PI;            // v of envmap_directions: row j at j / (H - 1)
    float t = (polar * float(size.y - 1) + 0.5) / float(size.y);  // GL texel centres at (j + 0.5) / H
    vec3 P = texture(u_sky_specular, vec2(u, t)).rgb;
    float x = clamp(nv * 32.0 - 0.5, 0.0, 31.0);
    int i0 = int(floor(x));
    int i1 = min(i0 + 1, 31);
    float e = mix(u_spec_albedo[i0], u_spec_albedo[i1], x - float(i0));
    return e * P;
}

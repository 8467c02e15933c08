// The branch pass (Kusternig 2009, section 3.3.1 and Fig. 3.1): bark albedo texture, tangent-space
// normal mapping and parallax mapping with offset limiting (lib/parallax.glsl), Lambertian reflection
// of the shadow-mapped sun (section 3.3.2) and of the sky scaled by the per-vertex AO (section 3.4).
// realtime/bark_shading.py is the same, in NumPy.
//
// u_bark_mode: 2 = parallax + normal map + albedo map (the thesis's shader, default);
//              1 = normal map + albedo map, no parallax;
//              0 = the foundation's Lambert bark: constant u_bark_albedo (the albedo map's mean),
//                  geometric normal, no texture lookups.
// Per fragment, with N the interpolated normal (flipped towards the eye: branch tubes are open, so an
// open end shows the inside), V towards the eye, l towards the sun:
//   uv = u_bark_repeat * (mesh uv) (scenes.scene.BarkTextureSpec.repeat tiles around each branch);
//   tangent frame T = normalize(t - N0 (N0.t)), B = sign(w) cross(N0, T) from the unflipped N0, so the
//     inside is the mirror image of the outside (as Mitsuba's twosided BSDF around its normalmap);
//   v_ts = (V.T, V.B, V.N); uv' = parallax_offset_limited(uv, h(uv), v_ts, u_parallax_scale);
//   albedo R = albedo_map(uv'); n = normalize(x T + y B + z N) with (x, y, z) = normal_map(uv');
//   L = R / pi * (E_sun V_sm [N.l > 0] max(n.l, 0) + E_sky(n) AO).
// [N.l > 0]: no sun reaches a surface from behind its geometric side, whatever the mapped normal says
// (Mitsuba's normalmap BSDF drops such light too). Textures repeat; the mip level comes from the
// unshifted uv (textureGrad), so the parallax shift does not change the filter footprint.
#include "bark_lambert.glsl"
#include "parallax.glsl"
#include "shadow.glsl"
#include "ambient.glsl"
#include "tangent_frame.glsl"

uniform int u_bark_mode;
uniform vec3 u_bark_albedo;             // mode 0: the albedo map's mean (scenes.scene.Scene.bark_reflectance)
uniform sampler2D u_bark_albedo_map;    // linear RGB reflectance
uniform sampler2D u_bark_normal;        // tangent-space normals, signed components
uniform sampler2D u_bark_height;        // R: height in [0, 1]
uniform float u_parallax_scale;         // relief depth in texture-coordinate units (BarkTextureSet.parallax_scale)
uniform float u_bark_repeat;            // tiles per mesh uv unit
uniform vec3 u_camera_pos;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_irradiance;

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_ao_front;
in vec4 v_tangent;

out vec4 frag_color;

void main()
{
#ifdef UNSHADED
    vec3 flat_albedo = u_bark_mode == 0 ? u_bark_albedo : texture(u_bark_albedo_map, u_bark_repeat * v_uv).rgb;
    frag_color = vec4(flat_albedo * u_sky_radiance, 1.0);
    return;
#endif
    vec3 N0 = normalize(v_normal);
    vec3 V = normalize(u_camera_pos - v_world);
    vec3 N = dot(N0, V) < 0.0 ? -N0 : N0;
    vec3 l = u_sun_dir;
    vec3 albedo = u_bark_albedo;
    vec3 n = N;
    if (u_bark_mode != 0) {
        vec3 T, B;
        tangent_frame(N0, v_tangent, T, B);
        vec2 uv0 = u_bark_repeat * v_uv;
        vec2 uv = uv0;
        if (u_bark_mode == 2) {
            vec3 v_ts = vec3(dot(V, T), dot(V, B), dot(V, N));
            uv = parallax_offset_limited(uv0, texture(u_bark_height, uv0).r, v_ts, u_parallax_scale);
        }
        vec2 dx = dFdx(uv0), dy = dFdy(uv0);
        albedo = textureGrad(u_bark_albedo_map, uv, dx, dy).rgb;
        vec3 nt = textureGrad(u_bark_normal, uv, dx, dy).xyz;
        n = normalize(nt.x * T + nt.y * B + nt.z * N);
    }
    float facing = dot(N, l) > 0.0 ? 1.0 : 0.0;
    vec3 E_sun = u_sun_irradiance * (facing * sun_visibility(v_world, N, l));
    frag_color = vec4(bark_lambert_radiance(albedo, n, l, E_sun, ambient_irradiance(n, v_ao_front, u_sun_irradiance)), 1.0);
}

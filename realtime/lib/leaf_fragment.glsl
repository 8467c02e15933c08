// What both leaf fragment shaders (leaf_lambert.frag.glsl, leaf_hl2.frag.glsl) read: the front maps,
// the sun, the camera, the alpha test, and forward.vert.glsl's outputs.
uniform sampler2D u_albedo;        // front RGB diffuse reflectance, A = leaf mask (unit 0)
uniform sampler2D u_translucency;  // front RGB diffuse transmittance (unit 1)
// u_camera_pos, u_sun_dir, u_sun_irradiance: the per-frame block
#include "frame.glsl"
#include "lod_dither.glsl"
uniform float u_alpha_cutoff;
uniform int u_translucency_enabled;
uniform vec3 u_translucency_scale = vec3(1.0);  // ShadingParams: scale times tint, on all transmitted light
uniform vec3 u_leaf_mean_albedo;        // the front's mean reflectance and transmittance (LOD contrast correction)
uniform vec3 u_leaf_mean_translucency;

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in float v_lod_dither;   // level-of-detail cross-fade (lib/lod_dither.glsl)
in vec3 v_ao_front;
in vec3 v_ao_back;

out vec4 frag_color;

// The front albedo (RGB, A = coverage) at this fragment; the fragment is discarded where A is below
// the alpha cutoff (the alpha test, thesis section 6.2.2) or where the level-of-detail cross-fade
// drops it (lib/lod_dither.glsl).
vec4 leaf_albedo_alpha_tested()
{
    if (lod_dithered_out(v_lod_dither, gl_FragCoord.xy))
        discard;
    vec4 albedo = texture(u_albedo, v_uv);
    if (albedo.a < u_alpha_cutoff)
        discard;
    return albedo;
}

// The view-side test of both leaf shaders: N the interpolated unit normal, V the unit direction to the
// eye; true where the front side (the side N points to) is seen.
bool leaf_view(out vec3 N, out vec3 V)
{
    N = normalize(v_normal);
    V = normalize(u_camera_pos - v_world);
    return dot(N, V) >= 0.0;
}

// RenderOptions.shading = "unshaded", the benchmark baseline of thesis Table 6.1: the albedo lit by the
// sky term alone (lib/sky.glsl's u_sky_radiance), no per-pixel lighting; returns from main().
#ifdef UNSHADED
#define LEAF_UNSHADED_RETURN(albedo) { frag_color = vec4((albedo).rgb * u_sky_radiance, 1.0); return; }
#else
#define LEAF_UNSHADED_RETURN(albedo)
#endif

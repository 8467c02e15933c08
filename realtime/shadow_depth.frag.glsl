// The shadow pass: depth from the sun (linear: orthographic projection) and its moments for VSM.
// Leaves are alpha tested, so they cast leaf-shaped shadows.
uniform sampler2D u_albedo;   // leaf albedo, A = mask
uniform int u_alpha_test;     // 1 for leaves, 0 for branches
uniform float u_alpha_cutoff;

#include "lod_dither.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in float v_lod_dither;   // level-of-detail cross-fade (lib/lod_dither.glsl)

out vec2 frag_moments;

void main()
{
    if (lod_dithered_out(v_lod_dither, gl_FragCoord.xy))
        discard;
    if (u_alpha_test != 0 && texture(u_albedo, v_uv).a < u_alpha_cutoff)
        discard;
    float z = gl_FragCoord.z;
    frag_moments = vec2(z, z * z);
}

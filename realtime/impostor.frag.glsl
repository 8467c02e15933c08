// The far level of detail (realtime/lod/impostor.py), one program per pass:
//   (default) colour: the blended views lit as the Lambertian leaf (lib/leaf_lambert.glsl: sun through
//             the shadow map, AO-scaled sky on both sides, Lambertian translucency);
//   DEPTH_PASS: the depth-first pass's linear depth (realtime/pipeline/depth.frag.glsl's output);
//   SHADOW_PASS: the shadow pass's depth and moments (shadow_depth.frag.glsl's output).
// Every pass writes the blended surface's depth (the baked depth along the view), so the impostor
// meets the ground and its neighbours where the tree would, and casts and receives its shadow there.
// Coverage becomes fragments by hashed alpha (Wyman & McGuire 2017): a fragment survives where the
// blended coverage exceeds a per-pixel hash, so a crown keeps its mean coverage at every mip level.
uniform sampler2D u_imp_albedo;         // premultiplied by coverage (A)
uniform sampler2D u_imp_normal;         // 0.5 n + 0.5 (object space), A: depth; premultiplied
uniform sampler2D u_imp_translucency;   // RGB, A: the far side's mean AO; premultiplied
uniform sampler2D u_imp_ao;             // the seen side's AO, RGB; premultiplied
uniform int u_imp_frames;
uniform mat4 u_view_proj;
// u_camera_pos, u_sun_dir, u_sun_irradiance: the per-frame block
#include "frame.glsl"
#include "lod_dither.glsl"

#ifdef DEPTH_PASS
uniform vec3 u_camera_forward;
out float frag_depth;
#elif defined(SHADOW_PASS)
out vec2 frag_moments;
#else
#include "leaf_lambert.glsl"
#include "shadow.glsl"
uniform int u_translucency_enabled;
uniform vec3 u_translucency_scale = vec3(1.0);
out vec4 frag_color;
#endif

in vec3 v_world;
in vec4 v_local01;
in vec4 v_local23;
flat in vec4 v_weights;
flat in ivec2 v_cell0;
flat in vec3 v_view_dir;
flat in float v_radius_world;
flat in mat3 v_object_to_world;
flat in float v_lod_dither;

// a per-pixel uniform hash in [0, 1), independent of lod_noise's pattern (a PCG step, Jarzynski & Olano 2020)
float impostor_hash(vec2 frag_xy)
{
    uvec2 q = uvec2(ivec2(floor(frag_xy)));
    uint state = q.x * 747796405u + q.y * 2891336453u + 2654435769u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return float((word >> 22u) ^ word) * (1.0 / 4294967296.0);
}

void main()
{
    if (lod_dithered_out(v_lod_dither, gl_FragCoord.xy))
        discard;
    vec2 local[4] = vec2[](v_local01.xy, v_local01.zw, v_local23.xy, v_local23.zw);
    vec4 A = vec4(0.0), N = vec4(0.0), Tr = vec4(0.0), O = vec4(0.0);
    float inv_frames = 1.0 / float(u_imp_frames);
    for (int k = 0; k < 4; ++k) {
        float w = v_weights[k];
        if (w <= 0.0 || any(lessThan(local[k], vec2(0.0))) || any(greaterThan(local[k], vec2(1.0))))
            continue;   // outside this view's cell: nothing of the tree there
        vec2 uv = (vec2(v_cell0 + ivec2(k & 1, k >> 1)) + local[k]) * inv_frames;
        A += w * texture(u_imp_albedo, uv);
        N += w * texture(u_imp_normal, uv);
#if !defined(DEPTH_PASS) && !defined(SHADOW_PASS)
        Tr += w * texture(u_imp_translucency, uv);
        O += w * texture(u_imp_ao, uv);
#endif
    }
    float alpha = A.a;
    if (alpha <= 1e-4 || alpha <= impostor_hash(gl_FragCoord.xy))
        discard;
    float inv = 1.0 / alpha;
    float depth = clamp(N.a * inv, 0.0, 1.0);
    vec3 surface = v_world + v_view_dir * (v_radius_world * (2.0 * depth - 1.0));
    vec4 clip = u_view_proj * vec4(surface, 1.0);
    gl_FragDepth = clamp(0.5 * clip.z / clip.w + 0.5, 0.0, 1.0);
#ifdef DEPTH_PASS
    frag_depth = dot(surface - u_camera_pos, u_camera_forward);
#elif defined(SHADOW_PASS)
    frag_moments = vec2(gl_FragDepth, gl_FragDepth * gl_FragDepth);
#else
    vec3 R = A.rgb * inv;
#ifdef UNSHADED
    frag_color = vec4(R * u_sky_radiance, 1.0);
    return;
#endif
    vec3 T = u_translucency_enabled != 0 ? u_translucency_scale * Tr.rgb * inv : vec3(0.0);
    // the blended normal; where the views' normals cancel (a texel of leaves facing every way, or two
    // views disagreeing) it has no direction, and the surface is taken to face the viewer
    vec3 nb = 2.0 * N.rgb * inv - 1.0;
    vec3 n = dot(nb, nb) > 1e-8 ? normalize(v_object_to_world * normalize(nb)) : v_view_dir;
    vec3 E_sun = u_sun_irradiance * sun_visibility(surface, n, u_sun_dir);
    vec3 E_view = ambient_irradiance(n, O.rgb * inv, u_sun_irradiance);
    vec3 E_back = ambient_irradiance(-n, vec3(Tr.a * inv), u_sun_irradiance);
    frag_color = vec4(leaf_lambert_radiance(R, T, n, u_sun_dir, E_sun, E_view, E_back), 1.0);
#endif
}

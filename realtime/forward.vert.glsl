// Forward geometry pass for branches and leaves: object space -> world space through the
// per-instance model matrix (instanced trees, thesis section 6.4.1), then clip space.
uniform mat4 u_view_proj;

// the same clip-space position in every program that uses this shader (depth-first pass, colour
// pass): without it, depth-equal tests between passes may fail (GLSL 4.30 spec, section 4.6.1)
invariant gl_Position;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_ao_front;  // per-vertex AO of the hemisphere around +normal (ones when AO is off)
in vec3 in_ao_back;   // ... and around -normal (leaves; branches repeat the front)
in mat4 in_model;   // per instance: scale, rotation about +Y, translation
in vec4 in_tangent; // +u tangent, w = handedness (leaves; read only by the thesis leaf shader and the animation)
in float in_lod_dither;  // per instance: the level-of-detail cross-fade (lib/lod_dither.glsl); 0 when unbound

#ifdef ANIMATE
// per-pass animation (realtime/animation/runtime.py "per-pass"): every pass bends the vertex itself
#include "animation/animate.glsl"
#endif

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_ao_front;
out vec3 v_ao_back;
out vec4 v_tangent;
flat out float v_lod_dither;

void main()
{
    vec3 p = in_position;
    vec3 n = in_normal;
    vec4 tg = in_tangent;
#ifdef ANIMATE
    animate_rest_vertex(p, n, tg, in_uv);
#endif
    vec4 world = in_model * vec4(p, 1.0);
    v_world = world.xyz;
    v_normal = mat3(in_model) * n;   // uniform scale: no inverse transpose needed
    v_tangent = vec4(mat3(in_model) * tg.xyz, tg.w);
    v_uv = in_uv;
    v_ao_front = in_ao_front;
    v_ao_back = in_ao_back;
    v_lod_dither = in_lod_dither;
    gl_Position = u_view_proj * world;
}

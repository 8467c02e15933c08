// The far level of detail (realtime/lod/impostor.py): one camera-facing card per tree instance, a
// grid of quads (in_corner in [-1, 1]^2) over the tree's bounding sphere, looking up the four atlas
// views around the view direction on the octahedral grid, bilinearly weighted.
//
// u_imp_ortho = 0: every card faces the eye u_imp_eye (colour and depth-first passes);
//               1: every card faces u_imp_view_dir (the shadow pass: towards the sun).
// ANIMATE: the card's vertices sway with the trunk and the first-level branches (sway() below); the
// atlas lookups use the rest position, so the texels move with the vertices.
uniform mat4 u_view_proj;
uniform vec3 u_imp_centre;      // bounding sphere, object space, metres
uniform float u_imp_radius;
uniform int u_imp_frames;       // views per side of the octahedral grid
uniform int u_imp_ortho;
uniform vec3 u_imp_view_dir;    // world, unit, towards the viewer (u_imp_ortho = 1)
uniform vec3 u_imp_eye;         // world (u_imp_ortho = 0)

// the card reaches this many radii out (perspective makes a near sphere look wider): CARD_MARGIN
const float IMP_CARD_MARGIN = 1.05;

in vec2 in_corner;
in mat4 in_model;        // per instance: scale, rotation about +Y, translation
in float in_lod_dither;  // per instance: the level-of-detail cross-fade (lib/lod_dither.glsl)

#include "octahedral.glsl"

#ifdef ANIMATE
#include "animation/animate.glsl"
uniform int u_sway_count;                 // first-level branches the card follows (impostor.sway_branches)
uniform int u_sway_branch[32];            // their columns of u_branch_data (MAX_SWAY_BRANCHES)
const float SWAY_TRUNK_WEIGHT = 0.05;     // the trunk's weight: points far from every branch follow it
const float SWAY_WIDTH = 0.35;            // Gaussian width of a branch's pull, fraction of its length

// The displacement of card point p (object space, rest) seen along v: the trunk's motion at p's height
// blended with each first-level branch's motion (animate_branch with the weights of a point on that
// branch: x0 where it leaves the trunk, x1 p's position along it), weighted by a Gaussian of p's
// distance to the branch in the card's plane.
vec3 sway(vec3 p, vec3 v)
{
    vec3 n = vec3(0.0, 1.0, 0.0);
    vec4 tg = vec4(1.0, 0.0, 0.0, 1.0);
    vec4 trunk0 = anim_branch_texel(0, 0);   // base point, L
    vec4 trunk1 = anim_branch_texel(0, 1);   // axis t
    vec3 moved = p;
    animate_branch(moved, n, tg, 0.0, vec4(clamp(dot(p - trunk0.xyz, trunk1.xyz) / trunk0.w, 0.0, 1.0), 0.0, 0.0, 0.0));
    vec3 acc = SWAY_TRUNK_WEIGHT * (moved - p);
    float wsum = SWAY_TRUNK_WEIGHT;
    for (int k = 0; k < u_sway_count; ++k) {
        int b = u_sway_branch[k];
        vec4 b0 = anim_branch_texel(b, 5);   // level 1: base point, L
        vec4 b1 = anim_branch_texel(b, 6);   // level 1: axis t
        vec4 a0 = anim_branch_texel(b, 0);   // its trunk: base point, L
        vec4 a1 = anim_branch_texel(b, 1);   // its trunk: axis t
        vec3 u = b0.xyz - p;
        u -= dot(u, v) * v;
        vec3 w = b0.w * b1.xyz;
        w -= dot(w, v) * v;
        float s = clamp(-dot(u, w) / max(dot(w, w), 1e-12), 0.0, 1.0);
        vec3 gap = u + s * w;
        float sigma = SWAY_WIDTH * b0.w;
        float wk = exp(-dot(gap, gap) / max(sigma * sigma, 1e-12));
        if (wk < 1e-3)
            continue;
        float x0 = clamp(dot(b0.xyz - a0.xyz, a1.xyz) / a0.w, 0.0, 1.0);
        float x1 = clamp(dot(p - b0.xyz, b1.xyz) / b0.w, 0.0, 1.0);
        vec3 pb = p;
        n = vec3(0.0, 1.0, 0.0);
        tg = vec4(1.0, 0.0, 0.0, 1.0);
        animate_branch(pb, n, tg, float(b), vec4(x0, x1, 0.0, 0.0));
        acc += wk * (pb - p);
        wsum += wk;
    }
    return acc / wsum;
}
#endif

out vec3 v_world;                 // the card point, world
out vec4 v_local01;               // the point in views 0 and 1 (cell coordinates in [0, 1]^2)
out vec4 v_local23;               // ... and in views 2 and 3
flat out vec4 v_weights;          // the four views' bilinear weights
flat out ivec2 v_cell0;           // view 0's cell (i, j); view k adds (k & 1, k >> 1)
flat out vec3 v_view_dir;         // world, unit, towards the viewer
flat out float v_radius_world;    // the bounding sphere's radius, world metres
flat out mat3 v_object_to_world;  // rotation of object-space normals into the world
flat out float v_lod_dither;

void main()
{
    mat3 M = mat3(in_model);
    float s2 = dot(M[0], M[0]);               // uniform scale, squared
    mat3 M_inv = transpose(M) / s2;
    vec3 v = u_imp_ortho != 0 ? normalize(M_inv * u_imp_view_dir)
                              : normalize(M_inv * (u_imp_eye - in_model[3].xyz) - u_imp_centre);
    vec3 right, up;
    frame_basis(v, right, up);
    vec3 q = IMP_CARD_MARGIN * u_imp_radius * (in_corner.x * right + in_corner.y * up);
    vec3 p = u_imp_centre + q;
#ifdef ANIMATE
    p += sway(p, v);
#endif
    vec4 world = in_model * vec4(p, 1.0);

    float last = float(u_imp_frames - 1);
    vec2 g = oct_encode(v) * last;
    vec2 i0 = clamp(floor(g), vec2(0.0), vec2(last - 1.0));
    vec2 f = g - i0;
    v_weights = vec4((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
    v_cell0 = ivec2(i0);
    vec2 local[4];
    for (int k = 0; k < 4; ++k) {
        vec3 r, u;
        frame_basis(oct_decode((i0 + vec2(float(k & 1), float(k >> 1))) / last), r, u);
        local[k] = 0.5 + 0.5 * vec2(dot(q, r), dot(q, u)) / u_imp_radius;
    }
    v_local01 = vec4(local[0], local[1]);
    v_local23 = vec4(local[2], local[3]);
    v_world = world.xyz;
    float scale = sqrt(s2);
    v_view_dir = normalize(M * v);
    v_radius_world = u_imp_radius * scale;
    v_object_to_world = M / scale;
    v_lod_dither = in_lod_dither;
    gl_Position = u_view_proj * world;
}

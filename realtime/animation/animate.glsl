// Tree animation of Kusternig 2009 chapter 5 (Habel et al. 2009), evaluated per vertex.
//
// ONE source for every pass (shadow, depth, colour, transform feedback): include it from a vertex
// shader in realtime/ by including the file "animation/animate.glsl" (or "animate.glsl" from a shader
// next to it; realtime.glsl.load_glsl expands the include) and call
//     animate_vertex(position, normal, tangent, uv, branch, weights, is_leaf);
// on the object-space rest attributes. The NumPy reference is realtime/animation/transform.py; the
// data layout is documented in realtime/animation/hierarchy.py (branch data texture, thesis Fig. 5.8)
// and realtime/animation/motion.py (motion textures, thesis 5.4). Units: metres, seconds.
//
// Textures are read with texelFetch only (bilinear / trilinear weights computed here), so that every GPU
// filters identically (hardware filtering uses 8-bit weights on many GPUs).
//
// animate_rest_vertex() is the call both including shaders make: it reads the per-vertex animation
// attributes declared here (in_branch, in_weights: realtime/animation/runtime.py fills them) and the
// pass flag u_leaf_pass.

uniform int u_leaf_pass;               // 1 while the leaf mesh is drawn
in float in_branch;                    // the branch whose column of u_branch_data the vertex reads
in vec4 in_weights;                    // the vertex's hierarchy weights (realtime/animation/hierarchy.py)

uniform sampler2D u_branch_data;       // RGBA32F, 21 rows per block, one column per branch
uniform sampler2DArray u_motion;       // RG32F, one layer per hierarchy level (R: along r, G: along s)
uniform sampler3D u_leaf_noise;        // RGBA32F (R, G lateral, B torsion)

uniform float u_time;                  // s
uniform float u_phase;                 // s, per-tree offset (thesis 5.5.3)
uniform vec4 u_amplitude;              // turbulent tip deflection per unit noise, fraction of L, per level
uniform vec4 u_speed;                  // trajectory speed per level, texture widths / s
uniform vec2 u_trajectory[4];          // unit trajectory direction per level (irrational slope)
uniform vec3 u_wind;                   // directional wind, object space (length: added deflection / L)
uniform float u_wind_strength;         // turbulent wind strength
uniform vec4 u_strength_gain;          // influence of wind strength per level (1, 2, 4, 8)
uniform float u_leaf_amplitude;        // rad per unit noise (lateral)
uniform float u_leaf_torsion;          // rad per unit noise (torsion about the leaf axis)
uniform vec3 u_leaf_velocity;          // leaf noise drift, texture widths / s
uniform float u_leaf_noise_scale;      // leaf noise texture widths per metre
uniform vec2 u_leaf_size;              // mean leaf width and length, m (torsion pivot)
uniform int u_simplified;              // 1: positions only, no length correction (thesis Table 6.1)
uniform int u_levels;                  // hierarchy levels evaluated (1..4, thesis 5.5.4)

const int ANIM_TEXTURE_ROWS = 21;

vec4 anim_branch_texel(int branch, int row)
{
    int width = textureSize(u_branch_data, 0).x;
    return texelFetch(u_branch_data, ivec2(branch % width, (branch / width) * ANIM_TEXTURE_ROWS + row), 0);
}

// bilinear lookup with wrap-around in layer `level` of the motion textures (texel centres at i + 0.5)
vec2 anim_motion(int level, vec2 uv)
{
    ivec2 size = textureSize(u_motion, 0).xy;
    vec2 c = fract(uv) * vec2(size) - 0.5;
    vec2 c0 = floor(c);
    vec2 f = c - c0;
    ivec2 i0 = (ivec2(c0) + size) % size;
    ivec2 i1 = (i0 + 1) % size;
    vec2 a = texelFetch(u_motion, ivec3(i0.x, i0.y, level), 0).rg;
    vec2 b = texelFetch(u_motion, ivec3(i1.x, i0.y, level), 0).rg;
    vec2 d = texelFetch(u_motion, ivec3(i0.x, i1.y, level), 0).rg;
    vec2 e = texelFetch(u_motion, ivec3(i1.x, i1.y, level), 0).rg;
    vec2 top = a * (1.0 - f.x) + b * f.x;
    vec2 bottom = d * (1.0 - f.x) + e * f.x;
    return top * (1.0 - f.y) + bottom * f.y;
}

// trilinear lookup with wrap-around in the leaf noise
vec3 anim_leaf_noise(vec3 uvw)
{
    ivec3 size = textureSize(u_leaf_noise, 0);
    vec3 c = fract(uvw) * vec3(size) - 0.5;
    vec3 c0 = floor(c);
    vec3 f = c - c0;
    ivec3 lo = (ivec3(c0) + size) % size;
    ivec3 hi = (lo + 1) % size;
    vec3 acc = vec3(0.0);
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                float w = (dx == 1 ? f.x : 1.0 - f.x) * (dy == 1 ? f.y : 1.0 - f.y) * (dz == 1 ? f.z : 1.0 - f.z);
                ivec3 i = ivec3(dx == 1 ? hi.x : lo.x, dy == 1 ? hi.y : lo.y, dz == 1 ? hi.z : lo.z);
                acc += w * texelFetch(u_leaf_noise, i, 0).rgb;
            }
    return acc;
}

// arc-length density of the sheared beam y -> amp * (c2 y^2 + c4 y^4)
float anim_stretch(float y, float amp, float c2, float c4)
{
    float g = amp * y * (2.0 * c2 + 4.0 * c4 * y * y);
    return sqrt(1.0 + g * g);
}

// rotate v in the plane of unit t and slope vector g (normal to t): t -> (t + g) / s, s = sqrt(1 + |g|^2)
vec3 anim_rotate_bend(vec3 v, vec3 t, vec3 g, float s)
{
    vec3 gs = g / s;
    float cm1 = -dot(g, g) / (s * (s + 1.0));
    float tv = dot(t, v);
    float gv = dot(gs, v);
    return v + tv * (cm1 * t + gs) - gv * t - (s / (s + 1.0)) * gv * gs;
}

// Rodrigues rotation by the rotation vector omega (radians)
vec3 anim_rotate_vector(vec3 v, vec3 omega)
{
    float a = length(omega);
    float h = 0.5 * a;
    float sa = a < 1e-6 ? 1.0 : sin(a) / a;
    float sh = a < 1e-6 ? 1.0 : sin(h) / h;
    float k2 = 0.5 * sh * sh;
    vec3 c1 = cross(omega, v);
    return v + sa * c1 + k2 * cross(omega, c1);
}

// The branch hierarchy (thesis 5.5.1): twigs first, trunk last; each level bends the vertex about the
// point of that level's branch it hangs on (weights[k] = its normalised position x there).
void animate_branch(inout vec3 p, inout vec3 n, inout vec4 tg, float branch, vec4 weights)
{
    int b = int(branch + 0.5);
    float time = u_time + u_phase;
    for (int k = 3; k >= 0; --k) {
        float x = weights[k];
        if (k >= u_levels || x <= 0.0)
            continue;                               // dynamic branching: unused levels cost nothing
        vec4 q0 = anim_branch_texel(b, 5 * k + 0);  // base point, L
        vec4 q1 = anim_branch_texel(b, 5 * k + 1);  // t, c2
        vec4 q2 = anim_branch_texel(b, 5 * k + 2);  // r, c4
        vec4 q3 = anim_branch_texel(b, 5 * k + 3);  // s, amplitude scale
        vec4 q4 = anim_branch_texel(b, 5 * k + 4);  // noise start, speed scale, index
        vec3 t = q1.xyz, r = q2.xyz, s = q3.xyz;
        float len = q0.w, c2 = q1.w, c4 = q2.w;
        vec2 uv = q4.xy + (time * u_speed[k] * q4.z) * u_trajectory[k];
        vec2 m = anim_motion(k, uv);
        float turb = u_amplitude[k] * u_wind_strength * u_strength_gain[k];
        float ar = q3.w * (turb * m.x + dot(u_wind, r));
        float as_ = q3.w * (turb * m.y + dot(u_wind, s));
        vec3 a = ar * r + as_ * s;
        if (u_simplified != 0) {
            p += len * a * (x * x * (c2 + c4 * x * x));
            continue;
        }
        // length correction (thesis 5.2.2): slide back along the sheared curve to arc length x
        float amp = length(a);
        float y = x;
        for (int i = 0; i < 2; ++i) {
            float arc = y / 6.0 * (1.0 + 4.0 * anim_stretch(0.5 * y, amp, c2, c4) + anim_stretch(y, amp, c2, c4));
            y = max(y - (arc - x) / anim_stretch(y, amp, c2, c4), 0.0);
        }
        float u = y * y * (c2 + c4 * y * y);
        float du = y * (2.0 * c2 + 4.0 * c4 * y * y);
        vec3 g = a * du;
        float st = sqrt(1.0 + dot(g, g));
        vec3 rest = q0.xyz + x * len * t;
        vec3 bent = q0.xyz + len * (y * t + a * u);
        p = bent + anim_rotate_bend(p - rest, t, g, st);
        n = anim_rotate_bend(n, t, g, st);
        tg.xyz = anim_rotate_bend(tg.xyz, t, g, st);
    }
}

// A leaf (thesis 5.5.2): its twig's motion, then lateral motion and torsion about the petiole.
void animate_leaf(inout vec3 p, inout vec3 n, inout vec4 tg, vec2 uv, float branch, vec4 weights)
{
    animate_branch(p, n, tg, branch, weights);
    float time = u_time + u_phase;
    vec3 bit = tg.w * cross(n, tg.xyz);
    vec3 pivot = p - (uv.x - 0.5) * u_leaf_size.x * tg.xyz - uv.y * u_leaf_size.y * bit;
    vec3 m = anim_leaf_noise(p * u_leaf_noise_scale + time * u_leaf_velocity);
    vec3 omega = u_wind_strength * (u_leaf_amplitude * (m.x * n + m.y * tg.xyz) + u_leaf_torsion * m.z * bit);
    p = pivot + anim_rotate_vector(p - pivot, omega);
    if (u_simplified == 0) {
        n = anim_rotate_vector(n, omega);
        tg.xyz = anim_rotate_vector(tg.xyz, omega);
    }
}

void animate_vertex(inout vec3 p, inout vec3 n, inout vec4 tg, vec2 uv, float branch, vec4 weights, bool is_leaf)
{
    if (is_leaf)
        animate_leaf(p, n, tg, uv, branch, weights);
    else
        animate_branch(p, n, tg, branch, weights);
}

// animate_vertex() on the rest pose (position, normal, tangent, uv) with this vertex's attributes
void animate_rest_vertex(inout vec3 position, inout vec3 normal, inout vec4 tangent, vec2 uv)
{
    animate_vertex(position, normal, tangent, uv, in_branch, in_weights, u_leaf_pass != 0);
}

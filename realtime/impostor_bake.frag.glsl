// The impostor bake (realtime/lod/impostor.py): one orthographic view of the full tree per atlas cell,
// drawn with forward.vert.glsl. Every output is premultiplied by coverage (1 here, 0 where nothing is
// drawn: the clear), so that the atlas's mipmaps average what is there.
//   0: diffuse reflectance of the side seen (leaves: the albedo map, alpha tested as in every pass;
//      bark: its mean albedo), A = coverage
//   1: unit normal turned towards the view, object space, 0.5 n + 0.5; A = depth along the view,
//      0.5 + 0.5 (x - c) . d / R
//   2: diffuse transmittance of the leaf (0 for bark); A = the mean AO of the far side
//   3: the multi-bounce AO of the side seen (thesis section 3.4), RGB
uniform sampler2D u_albedo;        // leaf front reflectance, A = leaf mask
uniform sampler2D u_translucency;  // leaf front transmittance
uniform float u_alpha_cutoff;
uniform int u_is_leaf;
uniform vec3 u_bark_albedo;        // the bark albedo map's mean
uniform vec3 u_centre;             // bounding sphere, object space
uniform float u_radius;
uniform vec3 u_frame_dir;          // unit, towards the view

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_ao_front;
in vec3 v_ao_back;

layout(location = 0) out vec4 out_albedo;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_translucency;
layout(location = 3) out vec4 out_ao;

void main()
{
    vec3 R = u_bark_albedo, T = vec3(0.0);
    if (u_is_leaf != 0) {
        vec4 a = texture(u_albedo, v_uv);
        if (a.a < u_alpha_cutoff)
            discard;
        R = a.rgb;
        T = texture(u_translucency, v_uv).rgb;
    }
    vec3 n = normalize(v_normal);
    bool front = dot(n, u_frame_dir) >= 0.0;
    vec3 n_view = front ? n : -n;
    vec3 ao_view = front ? v_ao_front : v_ao_back;
    vec3 ao_far = front ? v_ao_back : v_ao_front;
    float depth = clamp(0.5 + 0.5 * dot(v_world - u_centre, u_frame_dir) / u_radius, 0.0, 1.0);
    out_albedo = vec4(R, 1.0);
    out_normal = vec4(0.5 * n_view + 0.5, depth);
    out_translucency = vec4(T, (ao_far.r + ao_far.g + ao_far.b) / 3.0);
    out_ao = vec4(ao_view, 1.0);
}

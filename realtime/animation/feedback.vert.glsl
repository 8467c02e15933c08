// Transform-feedback pass: animates each vertex once and writes the result back (the test pass of
// realtime/animation/feedback.py; the Direct3D 10 stream-out that thesis 6.3 suggests for reusing one
// animated buffer in the shadow, depth and colour passes).
#include "animate.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec4 in_tangent;
in vec2 in_uv;

out vec3 out_position;
out vec3 out_normal;
out vec4 out_tangent;

void main()
{
    vec3 p = in_position;
    vec3 n = in_normal;
    vec4 t = in_tangent;
    animate_rest_vertex(p, n, t, in_uv);
    out_position = p;
    out_normal = n;
    out_tangent = t;
    gl_Position = vec4(p, 1.0);
}

// The floor's transform-feedback pass (realtime/floor.py): the same vertices and the same 10-float
// capture layout as realtime/animation/feedback.vert.glsl, passed through unchanged.
in vec3 in_position;
in vec3 in_normal;

out vec3 out_position;
out vec3 out_normal;
out vec4 out_tangent;

void main()
{
    out_position = in_position;
    out_normal = in_normal;
    out_tangent = vec4(1.0, 0.0, 0.0, 1.0);
    gl_Position = vec4(in_position, 1.0);
}

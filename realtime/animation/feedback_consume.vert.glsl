// Reads a captured transform-feedback buffer as the later passes would (realtime/animation/feedback_variants.py):
// the positions as points, scaled into view; the image is never looked at.
in vec3 in_position;

void main()
{
    gl_Position = vec4(in_position * 1e-3, 1.0);
}

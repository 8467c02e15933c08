// The consumer draw's fragment shader (realtime/animation/feedback_variants.py): a constant.
out vec4 f_color;

void main()
{
    f_color = vec4(1.0);
}

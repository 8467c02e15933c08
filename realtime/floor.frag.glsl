// The floor's fragment shader (realtime/floor.py): a constant, for the geometry and every full-screen pass.
out vec4 f_color;

void main()
{
    f_color = vec4(0.5, 0.5, 0.5, 1.0);
}

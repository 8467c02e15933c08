// Per-frame camera and sun data: one std140 uniform block, written once per frame by
// SceneRenderer.begin_frame (realtime/forward.py) and bound at FRAME_BLOCK_BINDING for every pass that
// includes this file (the leaf and bark shaders, the depth-first pass).
layout(std140) uniform FrameData
{
    vec4 frame_camera_pos;      // xyz: the eye, world metres
    vec4 frame_sun_dir;         // xyz: towards the sun, unit
    vec4 frame_sun_irradiance;  // rgb: W m^-2 on a surface facing the sun
};

#define u_camera_pos (frame_camera_pos.xyz)
#define u_sun_dir (frame_sun_dir.xyz)
#define u_sun_irradiance (frame_sun_irradiance.rgb)

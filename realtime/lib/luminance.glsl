// Relative luminance of linear Rec. 709 / sRGB primaries (ITU-R BT.709-6, item 3.2; the same weights as
// scenes.colour.luminance on the Python side).
float luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }

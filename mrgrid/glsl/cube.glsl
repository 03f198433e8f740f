// mrgrid conventions, GLSL side (the numpy side is mrgrid/conventions; docs/conventions.md 2).
// A function library: paste this text after the shader's `#version` line (GLSL >= 330),
// e.g. `src = "#version 330\n" + mrgrid.conventions.glsl_source() + main_src`.
// Directions are in the world frame: site ENU, +X east, +Y north, +Z up.

#ifndef MRGRID_CUBE_GLSL
#define MRGRID_CUBE_GLSL

const float MRGRID_PI = 3.14159265358979323846;

// Cube maps: the world axes ARE the GL cube-map axes (face order +X -X +Y -Y +Z -Z,
// GL 4.5 Table 8.19).  A cube uploaded as ctx.texture_cube((S, S), C, cube.tobytes())
// from the numpy array cube[face, row, col, C] (= the bytes of the on-disk strip image)
// returns, through texture(samplerCube, mrgrid_cube_dir(d)), the texel baked for d.
vec3 mrgrid_cube_dir(vec3 dir_in_world)
{
    return dir_in_world;
}

// Equirect images (Blender/Cycles mapping, width = 2 * height): GL texture coordinates
// (u, v) of a world direction, matching equirect_px_from_dirs / (W, H).
// Upload the image exactly as it lies in the file, row 0 = TOP row of the image file
// as the first row of glTexImage2D (moderngl: ctx.texture((W, H), C, img.tobytes())
// with img[0] the top row, as OpenEXR/PIL read it); no flip.  Then v = 0 is the zenith.
// Sampler: repeat in u (texture.repeat_x = True), clamp in v (repeat_y = False).
// u jumps from 1 to 0 at the -X seam: with mipmaps use textureGrad or textureLod there.
vec2 mrgrid_equirect_uv(vec3 dir_in_world)
{
    float u = (MRGRID_PI - atan(dir_in_world.y, dir_in_world.x)) / (2.0 * MRGRID_PI);
    float v = atan(length(dir_in_world.xy), dir_in_world.z) / MRGRID_PI;
    return vec2(u, v);
}

#endif

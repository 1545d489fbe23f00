// shadow.vert: the shadow map's pass (lecture.gpu.render, shape shadow_scene): the scene's meshes
// seen from the key light (u_light_vp, lecture.model.shadows.lightViewProjection).
in vec3 in_position;
uniform mat4 u_light_vp;
out vec3 v_position;
void main() {
    v_position = in_position;
    gl_Position = u_light_vp * vec4(in_position, 1.0);
}

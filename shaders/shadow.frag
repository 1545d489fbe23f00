// shadow.frag: each texel of the shadow map keeps the distance from the key light to the nearest
// surface it sees (Williams 1978, "Casting Curved Shadows on Curved Surfaces"); the back faces are
// drawn (front faces culled), so a lit surface's own distance is never the stored one.
in vec3 v_position;
uniform vec3 u_light_pos;
out float distance;
void main() {
    distance = length(v_position - u_light_pos);
}

// ops.asp: every operator and every primitive of the prelude, once or more.
action Wait, Go, Turn, Stop;

input pos: vec[m];
input vel: vec[m/s];
input others[2]: vec[m];
input heading: num[rad];
input speed: num[m/s];
input gain: num;
input clear: bool;
input flags[2]: bool;

param reach: m = 150 cm;
param fast: m/s = 1.2 m/s;
param tilt: rad = 30 deg;
param scale: 1 = 0.5;

from Wait {
    to Go   when clear && norm(pos) + dist(pos, others[0]) / 2 > reach * scale;
    to Turn when abs(angle_diff(angle(vel), heading)) >= tilt || !flags[1];
    to Stop when dot(pos, vel) < 0 m^2/s && cross(others[0], others[1]) != 0 m^2;
}
from Go {
    to Stop when sqrt(sq(speed)) <= fast - 0.1 m/s && (flags[0] == clear);
    to Turn when min(heading, tilt) < max(-tilt, heading) && sin(heading) * cos(heading) > 0.25;
    to Wait when (gain ^ 2) + gain ^ (1/2) + gain ^ -1 > 3 && -(pos - vel * 1 s).x < -pos.y;
}
from Turn {
    to Wait when vec(speed * 2 s, -pos.y).y == (others[1] / 2).y || gain * 2 != gain + gain;
}

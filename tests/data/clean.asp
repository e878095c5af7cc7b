// Everything here is fine: no diagnostics at all.
use socnav;

param near: m = 2.0 m;
param slow: m/s = 30 cm/s;
param turn: rad = 45 deg;
param wait: s = 1.5 s;

fn time_to(p: vec[m], v: vec[m/s]) -> num[s] = norm(p) / max(norm(v), 1 mm/s);
fn twice(x: num['D]) -> num['D] = x + x;

from GoAlone, Follow {
    to Halt when time_to(human_pos[0], human_vel[0] - robot_vel) < wait && human_present[0];
    to Pass when abs(angle_diff(angle(human_pos[0]), angle(goal))) < turn
              || twice(norm(human_pos[0])) > sq(near) / 1 m && norm(robot_vel) > slow;
}
from Halt {
    to Halt    when !door_open && norm(door_pos) < near;   // pin "stay" ahead of the next line
    to GoAlone when dot(goal, robot_vel) > 0 m^2/s && cross(goal, target) ^ (1/2) < 2 m;
}

// follow.asp: the "nice" hallway behaviour over the socnav domain, with a shared helper.
use socnav;

param near:    m   = 2.0 m;
param gap:     m   = 1.0 m;
param closing: m/s = 0.0 m/s;
param slow:    m/s = 0.2 m/s;

fn ahead(p: vec[m], v: vec[m/s]) -> bool = p.x > 0 m && (robot_vel - v).x > closing;

from GoAlone {
    to Halt   when !door_open && norm(door_pos) < near;
    to Pass   when human_present[0] && human_present[1] && (human_pos[1] - human_pos[0]).x > gap
                && ahead(human_pos[0], human_vel[0]) && norm(human_pos[0]) <= near;
    to Follow when human_present[0] && ahead(human_pos[0], human_vel[0]) && norm(human_pos[0]) <= near;
}
from Halt {
    to GoAlone when door_open;
}
from Follow, Pass {
    to Halt    when norm(robot_vel) < slow && !door_open;
    to GoAlone when !human_present[0] || norm(human_pos[0]) > near;
}

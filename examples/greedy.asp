// greedy.asp: a hurried hallway robot (a hand-written starting point for synthesis and
// repair).
// It overtakes a slower human when the side lane is free, and halts only when a collision is
// imminent.
use socnav;

param slower: m/s = 0.2 m/s;        // a human this much slower than the robot is worth passing
param lane_gap: m = 1.5 m;          // the side lane is free: the next human is this far beyond
param near: m = 3.0 m;              // humans closer than this affect the choice of action
param ttc: s = 1.0 s;               // time to collision below which the robot must halt
param done: m = 5.0 m;              // a pass is over once the nearest human ahead is this far away

// How fast a human closes in on the robot: minus the relative velocity along the line between
// them.
fn closing_speed(p: vec[m], v: vec[m/s]) -> num[m/s] = -dot(v - robot_vel, p) / norm(p);

// A collision is imminent when the time to reach the human (distance / closing speed) is below
// `ttc`; written as a product so that a human moving away (closing speed <= 0) never counts.
fn imminent(p: vec[m], v: vec[m/s]) -> bool = norm(p) < closing_speed(p, v) * ttc;

from GoAlone {
    to Halt   when imminent(human_pos[0], human_vel[0]);
    // a slower human ahead and a free side lane: overtake
    to Pass   when norm(human_pos[0]) < near
                && robot_vel.x - human_vel[0].x > slower
                && dist(human_pos[1], human_pos[0]) > lane_gap;
    // a slower human ahead but the lane is taken: follow until it frees up
    to Follow when norm(human_pos[0]) < near && robot_vel.x - human_vel[0].x > slower;
}
from Follow {
    to Halt    when imminent(human_pos[0], human_vel[0]);
    to Pass    when dist(human_pos[1], human_pos[0]) > lane_gap;   // the lane freed up: go round
    to GoAlone when norm(human_pos[0]) > near;
}
from Pass {
    to Halt    when imminent(human_pos[0], human_vel[0]);
    to GoAlone when norm(human_pos[0]) > done;                       // overtaken: the way is clear
}
from Halt {
    to GoAlone when !imminent(human_pos[0], human_vel[0]);           // halt no longer than needed
}

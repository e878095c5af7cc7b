// nice.asp: a courteous hallway robot (a hand-written starting point for synthesis and repair).
// It never overtakes: it falls in behind a slower human ahead, waits when it gets too close
// behind, and halts for a human coming towards it in its way. This is the decision logic of the
// Nice demonstrator (idipsc/sim/oracles.py, class Nice) at its nominal thresholds, without its
// reaction delay and slips. Inputs are in the robot frame (x forward); only the nearest human
// (slot 0) matters. An empty slot sits 100 m ahead at rest, but the tests below still ask
// human_present[0], as the demonstrator does.
use socnav;

param oncoming_vel: m/s = -0.3 m/s;   // walking towards the robot faster than this: oncoming
param path_halfwidth: m = 0.7 m;      // "in the way": this close to the robot's line ahead (|y|)
param halt_dist: m = 1.4 m;           // an oncoming human in the way this near: halt
param release_dist: m = 1.8 m;        // … and stay halted until it is further than this
param follow_dist: m = 3.5 m;         // a slower human ahead this near: fall in behind
param catch_up: m/s = 0.1 m/s;        // gaining on the human ahead faster than this: it is slower
param too_close: m = 2.0 m;           // following, but nearer than this: halt and let the gap open
param resume_dist: m = 2.3 m;         // … and stay halted until it is further than this
param clear_dist: m = 4.0 m;          // the human followed is further than this: go alone
param pull_away: m/s = -0.2 m/s;      // the human followed walks away faster than this: go alone

// The nearest human: how far it is, and how fast the robot gains on it along the hallway
// (> 0: catching up with it, or meeting it).
fn gap() -> num[m] = norm(human_pos[0]);
fn closing() -> num[m/s] = robot_vel.x - human_vel[0].x;

// Someone is walking towards the robot, and someone is near the robot's line ahead.
fn oncoming() -> bool = human_present[0] && human_vel[0].x < oncoming_vel;
fn in_path() -> bool = human_present[0] && abs(human_pos[0].y) < path_halfwidth;
// An oncoming human in the way: only halting lets them by, since Nice never steps round anyone.
fn blocked() -> bool = oncoming() && in_path();
// A human ahead going our way (or standing): someone to follow, or to wait behind.
fn leader() -> bool = human_present[0] && !oncoming();

// From every action but Halt, an oncoming human in the way comes first. That includes Pass: runs
// start in GoAlone and Nice never passes, but demonstrations of a robot that passes contain it.
from GoAlone, Follow, Pass {
    to Halt when blocked() && gap() < halt_dist;
}
from Follow {
    to Halt    when leader() && gap() < too_close;   // too close behind: let the gap open
    // nobody left to follow, they are far ahead, or they walk away from us: carry on alone
    to GoAlone when !human_present[0] || gap() > clear_dist || closing() < pull_away;
}
// Nice treats a Pass like GoAlone: it falls in behind a slower human rather than overtaking.
from GoAlone, Pass {
    to Follow when leader() && closing() > catch_up && gap() < follow_dist;
}
from Pass {
    to GoAlone when true;                            // … and otherwise stops passing
}
from Halt {
    // the oncoming human is still in the way and near: stay halted (the larger release distance
    // keeps the robot from starting and stopping at the edge of halt_dist)
    to Halt    when blocked() && gap() < release_dist;
    // the human ahead is still too near: wait until it has moved on
    to Halt    when leader() && gap() < resume_dist;
    to Follow  when leader() && gap() < follow_dist;
    // nobody to wait for or to follow. This is the negation of the line above (so it always holds
    // here), spelled out rather than `true` so that lines repair appends after it stay reachable.
    to GoAlone when !leader() || gap() >= follow_dist;
}

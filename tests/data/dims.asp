// Operands whose physical dimensions do not agree.
use socnav;

param near: m = 2.0 m;
param fast: m/s = 1.0 m/s;
param wait: s = 2 s;

fn reach(d: num[m], v: num[m/s]) -> num[s] = d / v;
fn wrong(d: num[m]) -> num[s] = d;                          // E: dim-mismatch@33

from GoAlone {
    to Halt   when norm(goal) + wait < near;                 // E: dim-mismatch@20
    to Halt   when norm(goal) - 1 s < near;                  // E: dim-mismatch
    to Halt   when norm(goal) < fast;                        // E: dim-mismatch@20
    to Halt   when norm(robot_vel) >= near;                  // E: dim-mismatch
    to Halt   when norm(goal) == wait;                       // E: dim-mismatch
    to Halt   when min(norm(goal), wait) < near;             // E: dim-mismatch@36
    to Halt   when max(near, fast) < near;                   // E: dim-mismatch
    to Halt   when dist(goal, robot_vel) < near;             // E: dim-mismatch@31
    to Halt   when reach(norm(goal), near) < wait;           // E: dim-mismatch@38
    to Halt   when sin(norm(goal)) < 0.5;                    // E: dim-mismatch@24
    to Halt   when cos(wait) < 0.5;                          // E: dim-mismatch
    to Halt   when angle_diff(angle(goal), near) < 1 rad;    // E: dim-mismatch
    to Halt   when norm(vec(1 m, 1 s)) < near;               // E: dim-mismatch
    to Halt   when norm(goal + robot_vel) < near;            // E: dim-mismatch
    to Halt   when sqrt(norm(goal)) < near;                  // E: dim-mismatch
    to Follow when sin(angle(goal)) < 0.5 && cos(2) < 1 && reach(norm(goal), fast) < wait;
}

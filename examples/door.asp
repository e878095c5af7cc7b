// door.asp: wait for a closed door, otherwise the "nice" hallway behaviour
use socnav;                          // stdlib/socnav.asp: actions and inputs of the hallway domain

param near: m = 2.0 m;               // a tunable threshold: name, unit, default
param gap: m = 1.0 m;
param closing: m/s = 0.0 m/s;
param door_stop: m = 1.5 m;

from GoAlone {
    to Halt   when !door_open && norm(door_pos) < door_stop;
    to Pass   when (human_pos[1] - human_pos[0]).x > gap
                && (robot_vel - human_vel[0]).x > closing
                && norm(human_pos[0]) <= near;
    to Follow when norm(human_pos[0]) <= near;
}
from Halt {
    to GoAlone when door_open && norm(human_pos[0]) > near;
}
from Follow, Pass {                  // one block may serve several source actions
    to GoAlone when norm(human_pos[0]) > near;
}

// What the policy guarantees in every state; `idipsc verify` proves both (docs/VERIFY.md).
property halts_at_door: from GoAlone always to Halt when !door_open && norm(door_pos) < door_stop;
property never_passes_far: never to Pass when norm(human_pos[0]) > near;

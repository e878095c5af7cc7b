// nice.asp: a courteous hallway robot (a hand-written starting point for synthesis and repair).
// It never overtakes: it falls in behind a human ahead, keeps at least `keep` from everyone, and halts
// when a human is close and coming towards it. An absent human sits 100 m ahead, so the distance tests
// below are false for empty slots without mentioning human_present.
use socnav;

param keep: m = 2.0 m;              // the distance Nice keeps from any human
param follow_range: m = 4.0 m;      // a human ahead closer than this is followed rather than ignored
param approach: m/s = 0.1 m/s;      // a closing speed above this counts as "coming towards the robot"

// How fast a human closes in on the robot: minus the relative velocity along the line between them.
fn closing_speed(p: vec[m], v: vec[m/s]) -> num[m/s] = -dot(v - robot_vel, p) / norm(p);

from GoAlone {
    // someone close and approaching: stop and let them by
    to Halt   when norm(human_pos[0]) < keep
                && closing_speed(human_pos[0], human_vel[0]) > approach;
    // someone ahead within range: fall in behind (Nice never passes)
    to Follow when human_present[0] && human_pos[0].x > 0 m && norm(human_pos[0]) < follow_range;
}
from Follow {
    to Halt    when norm(human_pos[0]) < keep;             // too close behind: keep the distance
    to GoAlone when norm(human_pos[0]) > follow_range;     // the human left: carry on alone
}
from Halt {
    // resume only with the distance kept and nobody approaching
    to Follow  when norm(human_pos[0]) >= keep
                 && closing_speed(human_pos[0], human_vel[0]) <= 0 m/s
                 && norm(human_pos[0]) < follow_range;
    to GoAlone when norm(human_pos[0]) >= follow_range;
}
from Pass {                         // Nice never chooses Pass; if it starts there, it stops passing
    to Follow  when norm(human_pos[0]) < follow_range;
    to GoAlone when true;
}

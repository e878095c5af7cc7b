// socnav.asp: the hallway social-navigation domain of the IDIPS paper.
// All inputs are in the robot frame: the robot at the origin, x pointing forward.
domain socnav;

action GoAlone, Halt, Follow, Pass;        // GoAlone is the initial action

input goal: vec[m];                        // the navigation goal
input target: vec[m];                      // the local navigation waypoint
input robot_vel: vec[m/s];                 // the robot's own velocity
input human_pos[3]: vec[m];                // the three nearest humans ahead, nearest first
input human_vel[3]: vec[m/s];
input human_present[3]: bool;              // false: that slot is empty (position 100 m ahead, at rest)
input door_open: bool;
input door_pos: vec[m];

// Operands of the wrong kind: bools in arithmetic, numbers where a bool is needed, vector products.
use socnav;

param near: m = 2.0 m;

from GoAlone {
    to Halt when door_open + 1 < 2;                       // E: type-mismatch@18
    to Halt when !near;                                   // E: type-mismatch
    to Halt when norm(goal);                              // E: type-mismatch@18
    to Halt when norm(goal * goal) < near;                // E: type-mismatch
    to Halt when 1 / goal == goal;                        // E: type-mismatch
    to Halt when door_open < human_present[0];            // E: type-mismatch
    to Halt when goal == target;                          // E: type-mismatch
    to Halt when near && door_open;                       // E: type-mismatch
    to Halt when near.x < near;                           // E: type-mismatch
    to Halt when norm(near) < near;                       // E: type-mismatch@23
    to Halt when door_open == human_present[1] && -goal.x < near;
}

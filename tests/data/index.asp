// Indices that are not constants in range, or that index something that is not an array.
use socnav;

input none[0]: bool;                              // E: bad-index@1

from GoAlone {
    to Halt when norm(human_pos[3]) < 1 m;        // E: bad-index@33
    to Halt when norm(human_pos[-1]) < 1 m;       // E: bad-index
    to Halt when norm(human_pos[1 + 1]) < 1 m;    // E: bad-index
    to Halt when norm(human_pos[0.5]) < 1 m;      // E: bad-index
    to Halt when norm(goal[0]) < 1 m;             // E: bad-index@23
    to Halt when norm(human_pos) < 1 m;           // E: bad-index
    to Halt when norm(human_pos[2]) < 1 m && human_present[2];
}

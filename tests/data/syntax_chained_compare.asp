// Comparisons do not chain: `a < b < c` is a syntax error, not (a < b) < c.
use socnav;

from GoAlone {
    to Halt when 0 m < norm(goal) < 1 m;  // E: syntax@35
}

// The file ends in the middle of a `to` line.
use socnav;

from GoAlone {
    to Halt when  // E: syntax

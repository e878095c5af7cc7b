// A `to` line without its `;` before the closing brace.
use socnav;

from GoAlone {
    to Halt when norm(goal) < 1 m }  // E: syntax@35

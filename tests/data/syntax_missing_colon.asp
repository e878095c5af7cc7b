// A param without the `:` before its unit.
use socnav;

param near m = 2 m;  // E: syntax@12

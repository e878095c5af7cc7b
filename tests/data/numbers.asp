// Number literals beyond the largest double are errors, also when a unit scales them past it.
use socnav;

param ok_big: m = 1e308 m;
param too_big: m = 1e309 m;             // E: bad-number@20
param scaled: m = 1e306 km;             // E: bad-number@19
param tiny: m = 1e-400 m;               // rounds to 0: not an error

from GoAlone {
    to Halt when norm(goal) < 2e400 m;  // E: bad-number@31
}

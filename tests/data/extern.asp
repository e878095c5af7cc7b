// An `extern fn` that no backend implements is an error where it is called.
use socnav;

extern fn teleport(v: vec[m]) -> num[m];

from GoAlone {
    to Halt when teleport(goal) < 1 m;                    // E: bad-extern@18
}

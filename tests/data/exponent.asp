// Exponents of `^` must be constant rational numbers; the base must be a number.
use socnav;

param near: m = 2.0 m;

from GoAlone {
    to Halt when norm(goal) ^ norm(goal) < near;          // E: bad-exponent@31
    to Halt when norm(goal) ^ (1 / 0) < near;             // E: bad-exponent
    to Halt when norm(goal) ^ 2 m < near;                 // E: bad-exponent
    to Halt when goal ^ 2 < near;                         // E: type-mismatch
    to Halt when norm(goal) ^ 2 < near ^ 2 && norm(goal) ^ (1/2) < near ^ 0.5 && near ^ -1 > 1 / near;
}

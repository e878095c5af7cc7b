// A name declared twice is reported at the second place, with a note at the first.
use socnav;

action Wait, Wait;              // E: duplicate@14 // R: duplicate
param near: m = 2.0 m;          // R: duplicate
param near: m = 3.0 m;          // E: duplicate@7
param goal: m = 1.0 m;          // E: duplicate
fn helper(x: num) -> num = x;   // R: duplicate
input helper: bool;             // E: duplicate

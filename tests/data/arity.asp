// Calls with the wrong number of arguments.
use socnav;

fn closer(a: num[m], b: num[m]) -> bool = a < b;

from GoAlone {
    to Halt when norm(goal, target) < 1 m;        // E: arity@18
    to Halt when min(norm(goal)) < 1 m;           // E: arity
    to Halt when closer(norm(goal));              // E: arity
    to Halt when closer(norm(goal), 1 m);
}

// folding.asp: constants that fold, lines that vanish, and subexpressions that are computed once.
action Idle, Run, Rest;

input x: num[m];
input y: num[m];
input on: bool;

param limit: m = 5 m;

from Idle {
    to Run  when false && on;                      // never taken: dropped
    to Run  when 1 / 0 > 1 && x > sin(30 deg) * 1 m;  // 1/0 > 1 folds to true; sin(30 deg) to a constant
    to Rest when -(-x) > limit && (x - y) * (x - y) > limit * limit;
    to Idle when (x - y) * (x - y) < 1 m^2 || !!on;
}
from Run {
    to Rest when true;                             // always taken: what follows is never reached
    to Idle when x > limit;
}
from Rest {
    to Idle when on == true && x ^ 2 > limit ^ 2 && x < x;
    to Run  when on != false && (x ^ 2 > limit ^ 2 || y > vec(2 m, 3 m).y);
}

// `??` holes: predicate holes and parameter holes whose dimension is inferred, and ones that cannot be.
use socnav;

param named: m = ??;

from GoAlone {
    to Halt   when ??;                                    // a predicate hole
    to Pass   when norm(human_pos[0]) < ?? && !??;        // a parameter hole in m, a predicate hole
    to Follow when min(norm(goal), ??) < named;           // inferred from min's other argument: m
    to Follow when norm(goal) + ?? > 1 m;                 // inferred from the other operand of +
    to Halt   when ?? < ??;                               // E: uninferable-hole@20 // E: uninferable-hole@25
    to Halt   when ?? + ?? < ??;                          // E: uninferable-hole
    to Halt   when norm(goal - ??) < 1 m;                 // E: uninferable-hole@32
}

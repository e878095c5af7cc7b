// `fn` helpers are inlined, so they cannot call themselves, directly or through another helper.
use socnav;

fn loop(x: num[m]) -> num[m] = loop(x);                   // E: recursive-fn@32
fn ping(x: num[m]) -> bool = pong(x);                     // reported once, where the cycle closes:
fn pong(x: num[m]) -> bool = ping(x);                     // E: recursive-fn@30
fn fine(x: num[m]) -> bool = x < 1 m;

from GoAlone {
    to Halt when fine(norm(goal));
}

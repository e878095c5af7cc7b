// cart.asp: a delivery cart on a track, with what it must never do written as properties that
// `idipsc verify` proves for every state. Its domain is declared inline, as thermostat.asp's is.
domain cart;

action Cruise, Slow, Stop;          // Cruise, the first, is the initial action

input gap: num[m];                  // free track ahead, to the next obstacle
input speed: num[m/s];              // the cart's own speed
input blocked: bool;                // the track sensor reports an obstacle on the track

param slow_gap: m = 6 m;            // slow down when the track ahead is this short
param stop_gap: m = 1.5 m;          // stop when it is this short
param reaction: s = 1.2 s;          // how far ahead the speed is extrapolated

assume gap >= 0 m;
assume speed >= 0 m/s;

// The gap left after `reaction` seconds at this speed.
fn gap_after_reaction() -> num[m] = gap - speed * reaction;

from Cruise {
    to Stop when blocked || gap_after_reaction() < stop_gap;
    to Slow when gap_after_reaction() < slow_gap;
}
from Slow {
    to Stop   when blocked || gap < stop_gap;
    to Cruise when !blocked && gap > slow_gap + 2 m;
}
from Stop {
    to Slow when !blocked && gap > stop_gap + 1 m;
}

property never_cruises_blocked: never to Cruise when blocked;
property stops_when_blocked: from Cruise, Slow always to Stop when blocked;
property never_cruises_close: from Slow, Stop never to Cruise when gap < slow_gap;

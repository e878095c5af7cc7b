// thermostat.asp: a room thermostat. Its domain is declared inline (no `use`), to show that the
// language is not tied to the hallway. Temperatures are plain numbers in degrees Celsius: the
// language has no temperature dimension, but times and rates are checked.
domain thermostat;

action Idle, Heat, Cool;            // Idle, the first, is the initial action

input temp: num;                    // room temperature, °C
input trend: num[1/s];              // how fast temp changes, °C per second
input since_switch: num[s];         // time since the action last changed
input window_open: bool;

param low: 1 = 19.5;                // heat when the room is heading below this
param high: 1 = 23;                 // cool when the room is heading above this
param band: 1 = 0.5;                // hysteresis: run until this far past the threshold
param lookahead: s = 5 min;         // how far ahead the trend is extrapolated
param min_rest: s = 90 s;           // the least time between switches (spares the compressor)

// The temperature `h` from now if the trend holds.
fn predicted(h: num[s]) -> num = temp + trend * h;

from Idle {
    to Heat when !window_open && since_switch > min_rest && predicted(lookahead) < low;
    to Cool when !window_open && since_switch > min_rest && predicted(lookahead) > high;
}
from Heat {
    to Idle when window_open || temp > low + band;     // an open window wastes the heat
}
from Cool {
    to Idle when window_open || temp < high - band;
}

// What it guarantees: `idipsc verify` proves these (docs/VERIFY.md) from the `assume` facts.
assume since_switch >= 0 s;         // the clock never runs backwards
property no_heat_with_window_open: never to Heat when window_open;
property rests_between_switches: from Idle never to Cool when since_switch <= min_rest;
property no_heat_when_warming: from Idle never to Heat when temp >= low && trend >= 0 s^-1;

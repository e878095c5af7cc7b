// Unknown unit symbols, units that do not match a param's declared unit, dimension variables misplaced.
use socnav;

param ok_cm: m = 30 cm;
param ok_speed: m/s = 1.5 m/s;
param ok_force: N = 2 kg*m/s^2;
param ok_rate: 1/s = 4 Hz;
param bad_literal: m = 2 furlong;      // E: bad-unit@26
param bad_declared: parsec = 1 m;      // E: bad-unit@21
param bad_speed: m/s = 1 m/s^2;        // E: param-dim@24
param bad_bare: m = 2;                 // E: param-dim
param bad_time: s = -3 m;              // E: param-dim
param bad_angle: rad = 1 m;            // E: param-dim
param dimvar: 'D = 1;                  // E: bad-unit@15

input odd: num[lightyear];             // E: bad-unit

from GoAlone {
    to Halt when norm(goal) < 2 m/parsec;  // E: bad-unit
    to Pass when norm(goal) < ok_cm;
}

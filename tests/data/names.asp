// Names that are not declared, actions that are not actions, functions used as values.
use socnav;

param near: m = 2.0 m;

from GoAlone {
    to Halt   when norm(gaol) < near;             // E: unknown-name@25
    to Pass   when nrm(goal) < near;              // E: unknown-name@20
    to Follow when goal.z < near;                 // E: unknown-name
    to Fly    when door_open;                     // E: unknown-action@8
    to goal   when door_open;                     // E: unknown-action
    to Halt   when Halt;                          // E: not-a-value@20
    to Halt   when norm < near;                   // E: not-a-value
}
from Teleport {                                   // E: unknown-action@6
    to Halt when door_open;
}

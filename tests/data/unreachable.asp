// `to` lines that can never be taken are warnings, not errors.
use socnav;

from GoAlone {
    to Halt   when false;                     // W: unreachable@5
    to Pass   when !true || false;            // W: unreachable
    to Follow when door_open;
}
from Halt {
    to GoAlone when true;
    to Pass    when door_open;                // W: unreachable@5
}
from Halt {
    to Follow  when door_open;                // W: unreachable
}

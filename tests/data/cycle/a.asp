// a.asp uses _b.asp, which uses a.asp back: a cycle, reported at the `use` that closes it.
use socnav;
use "_b.asp";

from GoAlone {
    to Halt when door_open;
}

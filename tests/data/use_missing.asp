// `use` of a stdlib module or a file that does not exist.
use socnav;
use hallway_v2;                 // E: use-not-found@1
use "no/such/file.asp";         // E: use-not-found

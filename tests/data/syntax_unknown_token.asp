// A character that starts no token.
use socnav;

param near: m = 2.0 m;
param far: m = 4 m @ 2;  // E: unknown-token@20

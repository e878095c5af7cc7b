// A declaration without its `;`: the parser stops at the next token, on the following line.
use socnav;

param near: m = 2.0 m
param gap: m = 1.0 m;  // E: syntax@1

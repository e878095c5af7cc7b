// A declaration without its `;`: the error points just after the end of the line that lacks it.
use socnav;

param near: m = 2.0 m  // E: syntax@22
param gap: m = 1.0 m;

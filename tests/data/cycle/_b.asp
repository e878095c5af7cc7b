// The other half of the cycle (a helper: tests compile only files not starting with `_`).
use "a.asp";                    // E: use-cycle@1

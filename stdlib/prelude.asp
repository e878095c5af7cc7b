// prelude.asp: the primitives every .asp file can use (implicitly `use`d by every file).
// Each `extern fn` is implemented by every backend (idipsc/prims.py gives the reference meaning);
// `'D` and `'E` are dimension variables, unified at each call.
domain prelude;

extern fn abs(x: num['D]) -> num['D];                       // |x|
extern fn sq(x: num['D]) -> num['D^2];                      // x * x
extern fn sqrt(x: num['D]) -> num['D^(1/2)];                // NaN below zero
extern fn min(a: num['D], b: num['D]) -> num['D];           // a if a <= b else b
extern fn max(a: num['D], b: num['D]) -> num['D];           // a if a >= b else b
extern fn norm(v: vec['D]) -> num['D];                      // sqrt(v.x*v.x + v.y*v.y)
extern fn dot(a: vec['D], b: vec['E]) -> num['D*'E];        // a.x*b.x + a.y*b.y
extern fn cross(a: vec['D], b: vec['E]) -> num['D*'E];      // a.x*b.y - a.y*b.x
extern fn dist(a: vec['D], b: vec['D]) -> num['D];          // norm(a - b)
extern fn angle(v: vec['D]) -> num[rad];                    // atan2(v.y, v.x), in (-pi, pi]
extern fn angle_diff(a: num[rad], b: num[rad]) -> num[rad]; // a - b wrapped to (-pi, pi]
extern fn sin(x: num[rad]) -> num;                          // also accepts a dimensionless argument
extern fn cos(x: num[rad]) -> num;                          // also accepts a dimensionless argument

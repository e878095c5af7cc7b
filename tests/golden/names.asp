// names.asp: identifiers that are keywords or reserved names in C, C++ or Python, or that the
// generated code uses itself. Every backend must rename them deterministically and keep them apart:
// `int` and `int_` (C), `lambda` and `lambda_` (Python), `_Bool` and `u_Bool` (both).
action NULL, step, default_params, _Bool, None;

input int: num[m];
input int_: num[m];
input default: vec[m];
input __x: bool;
input _y[2]: num[m];
input u_y: num[m];
input class: bool;
input s: num[m];
input p: num[m];
input errno: num;
input M_PI: num[rad];
input float: num;
input t1: num;

param lambda: m = 1 m;
param lambda_: m = 0.5 m;
param switch: 1 = 2;
param _Bool_: m = 3 m;
param u_Bool_: 1 = 0.1;
param near: m = 2 m;

from NULL, None {
    to step when int < lambda && int_ > lambda_ && !__x && norm(default) > near;
    to _Bool when class == __x || errno > switch;
}
from step {
    to default_params when _y[0] + _y[1] > _Bool_ && s < p && u_y > 0 m;
    to NULL when angle_diff(M_PI, 0 rad) > 0 rad && float * t1 > u_Bool_ && int >= near;
}

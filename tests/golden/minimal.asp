// minimal.asp: no inputs and no params (C still needs a member in each struct).
action Only, Other;

from Only {
    to Other when 2 > 1;
}

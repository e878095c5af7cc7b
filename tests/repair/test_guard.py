"""Guard repair and the objective: one named condition for a situation that overrides several actions,
and no change where the demonstrations give no reason for one."""

from __future__ import annotations

from functools import cache

import numpy as np
from repair_helpers import label, random_states

from idipsc import ir
from idipsc.analysis import vector
from idipsc.analysis.size import size_of
from idipsc.demos.examples import Examples
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.synth import objective
from idipsc.synth.idips import Options, repair

HALLWAY = """use socnav;
param near: m = 3.0 m;
param far: m = 4.0 m;
from GoAlone {
    to Follow when norm(human_pos[0]) < near;
}
from Follow {
    to GoAlone when norm(human_pos[0]) > far;
}
from Halt {
    to GoAlone when true;
}
"""
# The demonstrator: the hallway policy, except that before a closed door ahead it halts (and stays halted).
DOOR_TRUTH = HALLWAY.replace(
    "param far: m = 4.0 m;\n",
    "param far: m = 4.0 m;\nparam wait: m = 2.5 m;\n"
    "fn door_wait() -> bool = !door_open && norm(door_pos) < wait;\n"
    "from GoAlone, Follow, Halt {\n    to Halt when door_wait();\n}\n",
)


@cache
def _demos(text: str, n: int = 1500, seed: int = 3) -> Examples:
    truth = compile_file("truth.asp", text=text).policy
    assert truth is not None
    return label(truth, random_states(n, seed), ["GoAlone", "Follow", "Halt"])


def test_a_door_that_overrides_every_action_is_one_guard() -> None:
    res = repair("policy.asp", HALLWAY, _demos(DOOR_TRUTH), None, Options())
    kinds = [(c.kind, c.target) for c in res.changes]
    assert kinds[0] == ("guard", "Halt"), res.changes
    guard = res.changes[0]
    assert set(guard.source.split(", ")) == {"GoAlone", "Follow", "Halt"}
    assert len(guard.newly_satisfied) > 10 * len(guard.newly_broken)  # what --explain lists
    assert "fn halt_for_door() -> bool = " in res.text
    # first among each source's lines: the block stands before the file's first `from` block
    assert res.text.index("to Halt when halt_for_door();") < res.text.index("from GoAlone {")
    added = size_of(res.text).minus(size_of(HALLWAY))
    assert added.comparisons <= 2 and added.params <= 2, res.text
    assert compile_file("policy.asp", text=res.text).ok
    assert res.after.satisfaction > 0.99
    assert format_text(res.text) == res.text  # a formatted file stays formatted


def test_a_policy_the_demonstrations_agree_with_is_not_changed() -> None:
    res = repair("policy.asp", DOOR_TRUTH, _demos(DOOR_TRUTH), None, Options())
    assert res.text == DOOR_TRUTH and not res.changes


def test_one_contradicting_example_changes_nothing() -> None:
    ex = _demos(HALLWAY)
    nxt = ex.next.copy()
    i = int(np.flatnonzero(ex.prev == 0)[0])
    nxt[i] = 1  # one GoAlone step labelled Halt for no reason any input shows
    noisy = Examples(ex.domain, ex.inputs, ex.prev, nxt, ex.episode, ex.t, ex.weight, ex.source)
    res = repair("policy.asp", HALLWAY, noisy, None, Options())
    assert res.text == HALLWAY, res.diff


def test_repairing_twice_changes_nothing_the_second_time() -> None:
    demos = _demos(DOOR_TRUTH)
    once = repair("policy.asp", HALLWAY, demos, None, Options()).text
    twice = repair("policy.asp", once, demos, None, Options())
    assert twice.text == once, twice.diff


def test_a_change_pays_only_on_episodes_it_did_not_see() -> None:
    episode = np.repeat(np.arange(6), 10)
    folds = objective.episode_folds(episode)
    assert len(folds) == objective.FOLDS
    assert all(len(set(episode[f].tolist()) & set(episode[~f].tolist())) == 0 for f in folds)
    memorized = np.zeros(60, dtype=np.bool_)
    memorized[:10] = True  # what one episode alone shows

    def fit(train: np.ndarray):  # type: ignore[no-untyped-def]
        # a change fitted to the memorized examples it saw in training gains there and nowhere else
        seen = memorized & train
        return lambda test: float((seen & test).sum())

    assert objective.held_out_gain(fit, folds) == 0.0
    assert objective.pays(3.0, 1, switches=20) and not objective.pays(1.5, 1, switches=20)


def _comparisons(e: object) -> list[ir.Compare]:
    if isinstance(e, ir.Compare):
        return [e]
    if isinstance(e, ir.Logic):
        return _comparisons(e.left) + _comparisons(e.right)
    if isinstance(e, ir.Not):
        return _comparisons(e.operand)
    return []


def test_no_threshold_lands_outside_the_values_its_feature_takes() -> None:
    demos = _demos(DOOR_TRUTH)
    res = repair("policy.asp", HALLWAY, demos, None, Options())
    policy = compile_file("policy.asp", text=res.text).policy
    assert policy is not None
    params = policy.default_params()
    new = set(params) - {"near", "far"}
    checked = 0
    for rule in policy.rules:
        for cmp in _comparisons(rule.pred):
            if isinstance(cmp.right, ir.ParamRef) and cmp.right.name in new:
                values = vector.eval_expr(cmp.left, demos, params)
                assert values.min() <= params[cmp.right.name] <= values.max(), (cmp, res.text)
                checked += 1
    assert checked


# The demonstrator halts when a human comes near and leaves Halt, to Follow or GoAlone, once they are gone.
HALT_EXITS = """use socnav;
param near: m = 3.0 m;
param far: m = 4.0 m;
from GoAlone {
    to Halt when norm(human_pos[0]) < near;
}
from Halt {
    to Follow when norm(human_pos[0]) > far && human_pos[0].y > 0 m;
    to GoAlone when norm(human_pos[0]) > far;
}
"""


def test_a_stay_line_counts_every_demonstrated_exit_against_it() -> None:
    """In the target itself a guard is a stay line written first: it blocks every exit where it holds, the
    exits the policy gets wrong as much as the ones it gets right (`from Halt { to GoAlone when true; }`
    never leaves to Follow, and a guard holding there would keep it from ever learning to)."""
    from idipsc.analysis.lenient import LateStays
    from idipsc.synth import guard

    truth = compile_file("truth.asp", text=HALT_EXITS).policy
    policy = compile_file("policy.asp", text=HALLWAY).policy
    assert truth is not None and policy is not None
    ex = label(truth, random_states(600, 5), ["GoAlone", "Halt"])
    g = guard.groups(policy, ex, policy.default_params(), LateStays(ex, 0), "Halt", ["GoAlone", "Halt"])
    halt = ex.domain.actions.index("Halt")
    exits = (ex.prev == halt) & (ex.next != halt)
    to_follow = exits & (ex.next == ex.domain.actions.index("Follow"))
    assert to_follow.any()  # exits the policy (always to GoAlone) gets wrong …
    np.testing.assert_array_equal(g.neg["Halt"], exits)  # … count against a stay line all the same
    assert not (g.neg["GoAlone"] & (ex.prev == halt)).any()


def test_a_later_guard_goes_after_the_guards_before_it() -> None:
    """Guards are accepted best first (held-out gain); one found later is written after them, in the text
    and in the IR alike, so it never overrides a better one (a GoAlone guard before the door's kept a
    robot from halting at the door)."""
    from idipsc.synth import edit, guard

    text = DOOR_TRUTH
    comp = compile_file("policy.asp", text=text)
    assert comp.policy is not None
    e = edit.guard_block(comp, text, ["GoAlone", "Follow"], "GoAlone", "far_away()", after=1)
    new_text = edit.apply(text, [e])
    assert new_text.index("to Halt when door_wait();") < new_text.index("to GoAlone when far_away();") \
        < new_text.index("from GoAlone {")
    g = guard.Guard("GoAlone", ("GoAlone", "Follow"), "far_away", ir.Const(True, ir.BOOL), "true", (), 1.0, 1.0,
                    0, False)
    rules = guard.with_guard(comp.policy, g, "policy.asp", after=3).rules
    assert [(r.source, r.target) for r in rules[:5]] == [("GoAlone", "Halt"), ("Follow", "Halt"), ("Halt", "Halt"),
                                                         ("GoAlone", "GoAlone"), ("Follow", "GoAlone")]


def test_a_stay_line_counts_only_the_stays_it_decides() -> None:
    """A stay line's positives are the stays where the lines after it would leave: elsewhere the robot
    stays without it, and counting those (a hundred to each exit) made "stay whenever" look right."""
    from idipsc.synth.repair import rule_masks

    text = HALLWAY.replace("from GoAlone {", "from GoAlone {\n    to GoAlone when human_pos[0].x > 0 m;", 1)
    policy = compile_file("policy.asp", text=text).policy
    assert policy is not None
    ex = _demos(HALLWAY.replace("near: m = 3.0 m", "near: m = 2.0 m"), n=600)  # it follows later
    values, masks, _ = rule_masks(policy, ex, policy.default_params())
    stay, leave = policy.rules[0], policy.rules[1]
    assert (stay.source, stay.target, leave.target) == ("GoAlone", "GoAlone", "Follow")
    go_alone = ex.domain.actions.index("GoAlone")
    stays = (ex.prev == go_alone) & (ex.next == go_alone)
    np.testing.assert_array_equal(masks[0][0], stays & values[1])  # … where `to Follow` would fire
    assert stays.sum() > masks[0][0].sum() > 0


def test_a_call_of_a_fn_whose_body_is_an_or_is_not_parenthesized() -> None:
    from idipsc.synth.repair import _wrap

    body = ir.Logic("||", ir.Const(True, ir.BOOL), ir.Const(False, ir.BOOL))
    assert _wrap("halt_first()", body) == "halt_first()"
    assert _wrap("a || b", body) == "(a || b)" and _wrap("(a || b)", body) == "(a || b)"
    assert _wrap("(a) || (b)", body) == "((a) || (b))"

"""Repair keeps the properties its policy starts with proved: a change that would break one is refused."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "repair"))

from repair_helpers import label, random_states

from idipsc.pipeline import compile_file
from idipsc.synth.idips import Options, repair

# From GoAlone, never Halt while the door is open: proved of this policy, which never halts from there.
POLICY = """use socnav;
property no_halt_when_open: from GoAlone never to Halt when door_open;
from Halt {
    to GoAlone when true;
}
"""
# A demonstrator that halts whenever someone is close, open door or not.
TRUTH = """use socnav;
from GoAlone {
    to Halt when norm(human_pos[0]) < 2.0 m;
}
"""


def test_a_repair_that_would_break_a_proved_property_is_refused() -> None:
    truth = compile_file("truth.asp", text=TRUTH).policy
    assert truth is not None
    demos = label(truth, random_states(800, 5), "GoAlone")
    res = repair("policy.asp", POLICY, demos, None, Options())
    out = compile_file("policy.asp", text=res.text)
    assert out.ok and out.policy is not None
    assert "property no_halt_when_open" in res.text
    from idipsc.verify.prove import check_policy

    assert [o.status for o in check_policy(out.policy)] == ["proved"], res.text
    assert any("no_halt_when_open" in n for n in res.notes), res.notes

"""The real pips files: all read, counts and transitions as the README says, socnav mapping, round trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from idipsc.demos.examples import Examples
from idipsc.demos.info import demo_info
from idipsc.demos.load import load_demos, load_many
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.demos.pips import PIPS_SOCNAV_MAP, pips_domain, read_pips, read_varmap, write_pips
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import SOCNAV
from idipsc.units import Dim

from .support import PIPS

COUNTS = {"examples/toy.json": 100, "examples/del_1.json": 469, "examples/del_2.json": 528,
          "examples/del_3.json": 542, "examples/del_4.json": 388,
          "experiments/nice_dipr/merged.json": 1054, "experiments/nice_srtr/merged.json": 492}
DEMO_DIRS = ("examples", "experiments/nice_dipr", "experiments/nice_srtr")
DEMO_FILES = sorted(str(p.relative_to(PIPS)) for d in DEMO_DIRS for p in (PIPS / d).glob("*.json"))


def _switches(ex: Examples) -> dict[tuple[str, str], int]:
    info = demo_info(ex)
    return {(t.source, t.target): t.count for t in info.transitions if not t.stay}


def test_every_demonstration_file_is_listed() -> None:
    assert sorted(COUNTS) == DEMO_FILES


@pytest.mark.parametrize("name", DEMO_FILES)
def test_real_files_read_with_readme_counts(name: str) -> None:
    ex = read_pips(PIPS / name)
    assert len(ex) == COUNTS[name]
    assert (ex.episode == 0).all() and np.allclose(ex.t, np.arange(len(ex)) * 0.1)
    assert all(s == f"pips:{Path(name).stem}" for s in ex.source)


def test_del_1_transitions_and_domain() -> None:
    ex = read_pips(PIPS / "examples" / "del_1.json")
    assert _switches(ex) == {("GO_ALONE", "STOP"): 2, ("STOP", "FOLLOW"): 1, ("FOLLOW", "GO_ALONE"): 1}
    d = ex.domain
    assert d.actions == ("GO_ALONE", "STOP", "FOLLOW")
    assert d.input("target_vel") is not None and d.input("target_vel").dim == Dim.of(L=1, T=-1)  # type: ignore[union-attr]
    assert d.input("bot_theta").kind == "num"  # type: ignore[union-attr]


def test_nice_domain_uses_pips_names_and_says_what_it_skips() -> None:
    pf = pips_domain(PIPS / "experiments" / "nice_dipr" / "merged.json")
    names = [s.name for s in pf.domain.inputs]
    assert "DoorState" in names and "door_state" not in names  # pips knows variables by their `name`
    assert set(pf.skipped) == {"human_states", "free_path"}
    assert "317 of 1054" in pf.skipped["free_path"]


def test_socnav_mapping_of_nice_data() -> None:
    notes: list[Diagnostic] = []
    ex = read_pips(PIPS / "experiments" / "nice_dipr" / "merged.json", target_domain=SOCNAV, notes=notes)
    assert ex.domain == SOCNAV and len(ex) == 1054
    raw = json.loads((PIPS / "experiments" / "nice_dipr" / "merged.json").read_text())
    front = np.array([r["front_p"]["value"] for r in raw])
    present = ex.inputs["human_present"]
    assert np.array_equal(present[:, 0], np.hypot(*front.T) < 1000)  # the sentinel slots are absent
    assert (ex.inputs["human_pos"][~present] == (100.0, 0.0)).all()
    assert (ex.inputs["human_vel"][~present] == 0.0).all()
    assert np.array_equal(ex.inputs["human_pos"][present[:, 0], 0], front[present[:, 0]])
    assert np.abs(ex.inputs["human_pos"][present]).max() < 10  # real humans are near
    assert ex.inputs["door_open"].all() and (ex.inputs["door_pos"] == (100.0, 0.0)).all()
    assert (ex.inputs["robot_vel"] == 0.0).all()
    assert sum("robot_vel" in n.message for n in notes) == 1 and not any(n.is_error for n in notes)
    assert _switches(ex) == {("GoAlone", "Halt"): 3, ("Halt", "GoAlone"): 1, ("Halt", "Follow"): 2,
                             ("Follow", "GoAlone"): 2}
    assert PIPS_SOCNAV_MAP["DoorState"] == "door_open > 1"


def test_door_state_threshold_when_a_door_is_given(tmp_path: Path) -> None:
    raw = json.loads((PIPS / "experiments" / "nice_srtr" / "merged.json").read_text())[:20]
    for i, step in enumerate(raw):
        step["door_state"]["value"] = 2.0 if i >= 10 else 1.0
        step["door_pose"] = {"dim": [1, 0, 0], "type": "VEC", "name": "DoorPose", "value": [3.0, 0.5]}
    (tmp_path / "door.json").write_text(json.dumps(raw))
    ex = read_pips(tmp_path / "door.json", target_domain=SOCNAV)
    assert ex.inputs["door_open"].tolist() == [False] * 10 + [True] * 10
    assert (ex.inputs["door_pos"] == (3.0, 0.5)).all()


def test_pips_to_mcap_reads_as_read_pips(tmp_path: Path) -> None:
    for name in ("examples/del_1.json", "experiments/nice_dipr/merged.json"):
        direct = read_pips(PIPS / name)
        write_mcap(tmp_path / "p.mcap", direct)
        assert read_mcap(tmp_path / "p.mcap").equals(direct)
        mapped = read_pips(PIPS / name, target_domain=SOCNAV) if "nice" in name else None
        if mapped is not None:
            write_mcap(tmp_path / "s.mcap", mapped)
            assert read_mcap(tmp_path / "s.mcap", SOCNAV).equals(mapped)


def test_pips_writer_roundtrip(tmp_path: Path) -> None:
    ex = read_pips(PIPS / "examples" / "del_2.json")
    write_pips(tmp_path / "del_2.json", ex)  # the same name: the source label is pips:<stem>
    assert read_pips(tmp_path / "del_2.json").equals(ex)


def test_varmap_file_and_many_files(tmp_path: Path) -> None:
    (tmp_path / "map.json").write_text(json.dumps({"closest_pose": "x"}))
    assert read_varmap(tmp_path / "map.json") == {"closest_pose": "x"}
    (tmp_path / "map.toml").write_text('[varmap]\nfront_p = "human_pos[0]"\n')
    assert read_varmap(tmp_path / "map.toml") == {"front_p": "human_pos[0]"}
    with pytest.raises(InputFileError) as info:
        read_pips(PIPS / "examples" / "del_1.json", {"bot_pose": "nowhere"}, SOCNAV)
    assert info.value.diagnostics[0].code == "domain-mismatch"
    many = load_many([PIPS / "examples" / f"del_{k}.json" for k in (1, 2, 3, 4)], None)
    assert len(many) == 469 + 528 + 542 + 388 and len(np.unique(many.episode)) == 4
    windowed = load_demos(PIPS / "examples" / "del_1.json", None, window=3)
    assert int((windowed.prev != windowed.next).sum()) == 4 and 4 * 7 < len(windowed) < 4 * 7 + 50

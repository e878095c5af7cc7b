"""Windowing on a hand-made sequence, the facts of `demos info`, and the CLI's successful paths."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from idipsc.cli import main
from idipsc.demos.examples import Examples
from idipsc.demos.info import demo_info
from idipsc.demos.jsonl import read_jsonl
from idipsc.demos.mcap_format import read_mcap
from idipsc.demos.pips import read_pips
from idipsc.demos.window import window, window_mask
from idipsc.domain import Domain, InputSpec

from .support import PIPS, socnav_examples

D = Domain("d", ("A", "B"), (InputSpec("x", "num"),))


def _seq(actions: str, episodes: list[int]) -> Examples:
    """Examples whose `next` follows the letters, prev being the letter before (in the same episode)."""
    nxt = np.array(["AB".index(c) for c in actions], dtype=np.int64)
    ep = np.array(episodes, dtype=np.int64)
    prev = np.r_[nxt[:1], nxt[:-1]]
    prev[1:][ep[1:] != ep[:-1]] = nxt[1:][ep[1:] != ep[:-1]]
    n = len(nxt)
    return Examples(D, {"x": np.arange(n, dtype=np.float64)}, prev, nxt, ep, np.arange(n) * 0.1, np.ones(n),
                    ("",) * n)


def test_window_keeps_neighbours_of_switches_within_the_episode() -> None:
    #             0123456789012345
    ex = _seq("AAAAABBBBBBBBAAA", [0] * 10 + [1] * 6)
    # switches at 5 (A->B) and 13 (B->A, episode 1); index 10 starts episode 1 with B: no switch there
    assert np.flatnonzero(ex.prev != ex.next).tolist() == [5, 13]
    assert np.flatnonzero(window_mask(ex, 2, rest=0.0)).tolist() == [3, 4, 5, 6, 7, 11, 12, 13, 14, 15]
    assert np.flatnonzero(window_mask(ex, 0, rest=0.0)).tolist() == [5, 13]
    # episode 0 ends at 9: k = 5 around 5 reaches 9, never across into episode 1's 10
    assert np.flatnonzero(window_mask(ex, 5, rest=0.0)).tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11,
                                                                     12, 13, 14, 15]


def test_window_rest_sample_is_seeded() -> None:
    ex = socnav_examples(2000, seed=11)
    a, b = window_mask(ex, 3, seed=5), window_mask(ex, 3, seed=5)
    assert np.array_equal(a, b) and not np.array_equal(a, window_mask(ex, 3, seed=6))
    near = window_mask(ex, 3, rest=0.0)
    assert (a >= near).all() and a.sum() - near.sum() == round(0.1 * (~near).sum())
    kept = window(ex, 3, seed=5)
    assert len(kept) == a.sum() and np.array_equal(kept.inputs["goal"], ex.inputs["goal"][a])


def test_info_facts() -> None:
    ex = read_pips(PIPS / "examples" / "del_1.json")
    info = demo_info(ex, ["del_1.json"])
    assert (info.examples, info.episodes, info.switches) == (469, 1, 4)
    assert info.transitions[0].source == "GO_ALONE" and info.transitions[0].count == 277
    assert info.sources == (("pips:del_1", 469),) and info.t_min == 0.0 and abs(info.duration - 46.8) < 1e-9
    json.dumps(info.to_json())


def test_cli_info_and_convert(tmp_path: Path) -> None:
    runner = CliRunner()
    del1 = str(PIPS / "examples" / "del_1.json")
    r = runner.invoke(main, ["demos", "info", del1])
    assert r.exit_code == 0 and "469 examples" in r.stdout and "GO_ALONE  STOP" in r.stdout
    r = runner.invoke(main, ["demos", "info", "--format", "json", del1])
    assert r.exit_code == 0 and json.loads(r.stdout)["files"][0]["switches"] == 4
    nice = str(PIPS / "experiments" / "nice_dipr" / "merged.json")
    out = tmp_path / "nice.mcap"
    r = runner.invoke(main, ["demos", "convert", nice, str(out), "--domain", "socnav",
                             "--compression", "lz4"])
    assert r.exit_code == 0, r.stderr
    assert "wrote 1054 examples" in r.stderr and "robot_vel" in r.stderr  # the defaults are reported
    assert read_mcap(out).equals(read_pips(nice, target_domain=read_mcap(out).domain))
    r = runner.invoke(main, ["demos", "convert", str(out), str(tmp_path / "nice.jsonl")])
    assert r.exit_code == 0 and read_jsonl(tmp_path / "nice.jsonl").equals(read_mcap(out))
    r = runner.invoke(main, ["demos", "info", "--window", "2", str(out)])
    assert r.exit_code == 0 and "8 switches" in r.stdout
    r = runner.invoke(main, ["demos", "convert", del1, str(tmp_path / "x.csv")])
    assert r.exit_code == 2
    r = runner.invoke(main, ["demos", "info", "--domain", "nowhere", del1])
    assert r.exit_code == 2


def test_demo_options_decorator(tmp_path: Path) -> None:
    import click

    from idipsc.cli.demo_options import DemoOptions, demo_options, load_kwargs

    seen: list[DemoOptions] = []

    @click.command()
    @demo_options
    def cmd(demo_opts: DemoOptions) -> None:
        seen.append(demo_opts)

    (tmp_path / "map.json").write_text('{"front_p": "human_pos[0]"}')
    r = CliRunner().invoke(cmd, ["--salvage", "--window", "3", "--varmap", str(tmp_path / "map.json")])
    assert r.exit_code == 0, r.output
    assert seen == [DemoOptions(True, 3, tmp_path / "map.json", None)]
    kw = load_kwargs({"demo_opts": seen[0]})
    assert kw == {"salvage": True, "window": 3, "mapping": None, "varmap": {"front_p": "human_pos[0]"}}
    assert load_kwargs({"salvage": False, "window": None}) == {"salvage": False, "window": None,
                                                               "mapping": None, "varmap": None}

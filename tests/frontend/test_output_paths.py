"""Issue 20, class 8: outputs (`-o`, `demos convert DST`) are written as an editor writes a file.

A parent that is a file, a FIFO, a device or a directory is exit 2 naming the path (never 70, never a
hang); a symlink is written through to its target; an existing file keeps its mode and a new one gets
0666 & ~umask; Ctrl-C during a z3 solve exits 130 and writes nothing (a real subprocess, a real SIGINT).
"""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import socket
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc.cli import main
from idipsc.cli.base import INTERRUPT_GRACE
from idipsc.fileio import OutputError, write_atomic

ROOT = Path(__file__).resolve().parents[2]
TOY = ROOT / "tests" / "data" / "pips" / "examples" / "toy.json"  # 100 timesteps: a quick conversion


def _run(args: list[str]) -> tuple[int, str]:
    result = CliRunner().invoke(main, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr, result.stderr
    return result.exit_code, result.stderr


def _convert(dst: Path) -> tuple[int, str]:
    return _run(["demos", "convert", str(TOY), str(dst)])


def _leftovers(where: Path) -> list[Path]:
    return [p for p in where.rglob(".*.tmp")]


@pytest.fixture
def umask() -> Iterator[None]:
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_a_parent_that_is_a_file_is_exit_2(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    dst = tmp_path / "notes.txt" / "out.jsonl"
    code, err = _convert(dst)
    assert code == 2 and "notes.txt is not a directory" in err and str(dst) in err
    code, err = _run(["import-pips", str(ROOT / "tests" / "data" / "pips" / "policies" / "cobot"), "-o", str(dst)])
    assert code == 2 and "is not a directory" in err
    code, err = _run(["record", "--oracle", "door", "--episodes", "1", "-o", str(dst)])  # before simulating
    assert code == 2 and "is not a directory" in err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_symlink_is_written_through_to_its_target(tmp_path: Path, umask: None) -> None:
    target = tmp_path / "real.jsonl"
    target.write_text("old\n")
    target.chmod(0o640)
    link = tmp_path / "link.jsonl"
    link.symlink_to(target.name)
    assert _convert(link)[0] == 0
    assert link.is_symlink() and os.readlink(link) == target.name  # the link stays a link
    assert target.read_text().startswith('{"idips"')  # its target has the new content
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    dangling = tmp_path / "dangling.jsonl"
    dangling.symlink_to("made.jsonl")
    assert _convert(dangling)[0] == 0 and (tmp_path / "made.jsonl").is_file() and dangling.is_symlink()
    assert not _leftovers(tmp_path)


@pytest.mark.parametrize("kind", ["fifo", "device", "directory", "socket", "loop"])
def test_what_is_not_a_regular_file_is_refused_with_exit_2(tmp_path: Path, kind: str) -> None:
    dst = tmp_path / "out.jsonl"
    if kind == "fifo":
        os.mkfifo(dst)
    elif kind == "device":
        dst.symlink_to("/dev/null")  # `-o /dev/null` through a name the command accepts
    elif kind == "directory":
        dst.mkdir()
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(dst))
    else:
        dst.symlink_to("out.jsonl")
    began = time.monotonic()
    try:
        code, err = _convert(dst)
    finally:
        if kind == "socket":
            sock.close()
    assert time.monotonic() - began < 10  # a FIFO without a reader never blocks the write
    assert code == 2 and f"cannot write {dst}" in err, err
    words = {"fifo": "a FIFO", "device": "a character device", "directory": "a directory", "socket": "a socket",
             "loop": "symbolic links"}
    assert words[kind] in err
    if kind == "fifo":
        assert stat.S_ISFIFO(dst.stat().st_mode)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert not _leftovers(tmp_path)


def test_an_existing_file_keeps_its_mode(tmp_path: Path, umask: None) -> None:
    for mode in (0o600, 0o640, 0o755, 0o444):
        dst = tmp_path / f"m{mode:o}.jsonl"
        dst.write_text("old\n")
        dst.chmod(mode)
        assert _convert(dst)[0] == 0 and stat.S_IMODE(dst.stat().st_mode) == mode


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077, 0o027])
def test_a_new_file_gets_the_mode_the_umask_gives(tmp_path: Path, mask: int) -> None:
    old = os.umask(mask)
    try:
        write_atomic(tmp_path / "new.txt", "x")
        assert _convert(tmp_path / "new.jsonl")[0] == 0
    finally:
        os.umask(old)
    for name in ("new.txt", "new.jsonl"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~mask


# ---- fuzz: any tree of files, directories, symlinks and FIFOs -------------------------------------

_KINDS = ["file", "dir", "fifo", "link-file", "link-dir", "link-nowhere", "link-loop", "absent"]


def _make(path: Path, kind: str, root: Path) -> None:
    if kind == "file":
        path.write_bytes(b"before")
    elif kind == "dir":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "link-file":
        path.symlink_to(root / "other")
    elif kind == "link-dir":
        path.symlink_to(root / "elsewhere")
    elif kind == "link-nowhere":
        path.symlink_to(root / "nowhere" / "x")
    elif kind == "link-loop":
        path.symlink_to(path.name)


@given(layout=st.lists(st.sampled_from(_KINDS), min_size=1, max_size=4),
       data=st.binary(max_size=64))
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_fuzz_writing_outputs(tmp_path: Path, layout: list[str], data: bytes) -> None:
    """Each component of the output path is of a drawn kind. Writing either gives a regular file with the
    data (through any symlinks) or OutputError; never another exception, a leftover temp file, or a FIFO,
    directory or other file changed."""
    root = tmp_path / f"t{len(list(tmp_path.iterdir()))}"
    root.mkdir()
    (root / "elsewhere").mkdir()
    (root / "other").write_bytes(b"other")
    path = root
    for i, kind in enumerate(layout):
        path = path / f"c{i}"
        with contextlib.suppress(OSError):  # under a file or a FIFO nothing can be made: the rest is absent
            _make(path, kind, root)
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file() and not p.is_symlink()}
    try:
        write_atomic(path, data)
    except OutputError as exc:
        assert str(path) in exc.format_message()
    else:
        real = Path(os.path.realpath(path))
        assert stat.S_ISREG(real.stat().st_mode) and real.read_bytes() == data
        before.pop(real, None)
    for p, content in before.items():  # nothing else was touched
        assert p.read_bytes() == content
    assert not _leftovers(root)


# ---- Ctrl-C during a z3 solve ---------------------------------------------------------------------

def _rss_mb(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) // 1024
    except OSError:
        pass
    return 0


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="watches the solver's memory in /proc")
def test_ctrl_c_during_a_z3_solve_exits_130_and_writes_nothing(tmp_path: Path) -> None:
    """`repair --params-only` spends nearly all its time in one z3 MaxSMT call, whose memory grows by
    hundreds of MB a second while loading the policy and the demonstrations takes under 100 MB: SIGINT sent
    once the process passes 250 MB arrives inside z3. Before the fix z3 swallowed it: the repair went on,
    wrote the partial result and exited 4 (or 0)."""
    demos = tmp_path / "door.mcap"
    code, _ = _run(["record", "--oracle", "door", "--episodes", "4", "--seed", "1", "-o", str(demos)])
    assert code == 0
    out = tmp_path / "repaired.asp"
    args = [sys.executable, "-c", "from idipsc.cli import main; main()", "repair",
            str(ROOT / "examples" / "nice.asp"), str(demos), "--params-only", "--call-timeout", "60",
            "--min-score", "0", "--write-partial", "-o", str(out)]

    def cap_memory() -> None:  # whatever happens, the solver cannot take the machine's memory
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=cap_memory, cwd=tmp_path)
    try:
        began = time.monotonic()
        while proc.poll() is None and _rss_mb(proc.pid) < 250 and time.monotonic() - began < 120:
            time.sleep(0.02)
        assert proc.poll() is None, "the repair ended before z3 got going: the test no longer tests anything"
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        _, err = proc.communicate(timeout=30)
        waited = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert waited < INTERRUPT_GRACE + 5
    assert not out.exists() and not _leftovers(tmp_path)


def test_a_z3_loaded_late_in_a_command_leaves_ctrl_c_to_python() -> None:
    """eval, experiment, demo and teach load z3 only when they reach the work that needs it, after the
    command began: z3's own SIGINT handler must be off then too, or it swallows Ctrl-C again."""
    script = ("import sys\n"
              "from idipsc.cli.base import interrupts_reach_solvers\n"
              "assert 'z3' not in sys.modules\n"
              "with interrupts_reach_solvers():\n"
              "    import z3\n"
              "    inside = z3.get_param('ctrl_c')\n"
              "    z3.Solver().check()  # the library, loaded through its own loader, works\n"
              "print(inside, z3.get_param('ctrl_c'))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["false", "true"]

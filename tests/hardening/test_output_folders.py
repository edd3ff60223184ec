"""Output folders: a user's files are never touched, whatever --out and --force say."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from hardening_helpers import cli, snapshot, tiny_doc, write_yaml

from uascollab.errors import OutputDirError
from uascollab.outdir import (
    OUTPUT_MARKER,
    Terminated,
    atomic_output_dir,
    check_output_dir,
    unsafe_output_reason,
)


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A user's folder holding notes and a scenario, made the current folder; HOME is a
    sibling folder so that the home-folder rule is testable without touching ~."""
    home = tmp_path / "home"
    (home / "work").mkdir(parents=True)
    (home / "diary.txt").write_text("private\n")
    work = home / "work"
    (work / "notes.txt").write_text("my notes\n")
    (work / "sub").mkdir()
    (work / "sub" / "keep.txt").write_text("keep me\n")
    write_yaml(work / "tiny.yaml", tiny_doc())
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))  # not matplotlib's ~/.config
    monkeypatch.chdir(work)
    return work


def _commands(out: str, scenario: str = "tiny.yaml") -> list[list[str]]:
    return [
        ["run", scenario, "--no-plots", "--quiet", "--out", out, "--force"],
        ["compare", scenario, "--seeds", "1", "--planners", "astar", "--out", out, "--force"],
        ["intent-eval", "rec.txt", "--out", out, "--force"],
        ["sweep", scenario, "--runs", "1", "--out", out, "--no-progress", "--workers", "1"],
    ]


@pytest.mark.parametrize("out", [".", "..", "~", "/", "../..", "./sub/.."])
def test_unsafe_out_refused_and_nothing_touched(workdir: Path, out: str) -> None:
    (workdir / "rec.txt").write_text("0 1 0 0\n10 1 1 1\n")
    home = workdir.parent
    before = snapshot(home)
    target = str(Path(out).expanduser()) if out == "~" else out
    for argv in _commands(target):
        code, _, err = cli(argv)
        assert code == 2, (argv, err)
        assert "refused as an output folder" in err, err
        assert "Traceback" not in err
    assert snapshot(home) == before


def test_folder_holding_the_input_refused(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--out naming the folder that holds the scenario, from elsewhere, with --force."""
    elsewhere = workdir.parent.parent / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    before = snapshot(workdir)
    for argv in _commands(str(workdir), str(workdir / "tiny.yaml"))[:2]:
        code, _, err = cli(argv)
        assert code == 2
        assert "it holds the input file" in err
    assert snapshot(workdir) == before


def test_unsafe_reasons(workdir: Path) -> None:
    assert unsafe_output_reason(".") == "it is the current folder"
    assert unsafe_output_reason("..") == "it holds the current folder"
    assert unsafe_output_reason("/") == "it is the filesystem root"
    assert unsafe_output_reason(workdir.parent) in ("it holds the current folder",)
    assert unsafe_output_reason("fresh") is None
    assert unsafe_output_reason("sub", ["sub/keep.txt"]) == "it holds the input file sub/keep.txt"
    assert unsafe_output_reason("sub", ["missing/file.yaml"]) is None


@pytest.mark.parametrize("out", ["/proc/x", "notes.txt", "notes.txt/inner"])
def test_unwritable_out_refused_before_any_computation(
    workdir: Path, out: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import uascollab.sim

    def boom(*a: object, **k: object) -> None:
        raise AssertionError("the simulation started before the output folder was checked")

    monkeypatch.setattr(uascollab.sim, "simulate", boom)
    before = snapshot(workdir)
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", out, "--force"])
    assert code == 2, err
    assert out.split("/")[0] in err or "/proc" in err
    assert snapshot(workdir) == before


def test_force_replaces_only_the_output_folder(workdir: Path) -> None:
    out = workdir / "results"
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "results"])
    assert code == 0, err
    assert (out / OUTPUT_MARKER).is_file()
    (out / "old.txt").write_text("old")
    before = snapshot(workdir, exclude=out)
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "results",
                        "--force"])
    assert code == 0, err
    names = {p.name for p in out.iterdir()}
    assert "metrics.json" in names and "old.txt" not in names  # replaced, not merged
    assert snapshot(workdir, exclude=out) == before
    assert not [p for p in workdir.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


def test_force_never_replaces_a_folder_uascollab_did_not_write(workdir: Path) -> None:
    """``run --out notes --force`` deleted a user's folder (its files and sub-folders):
    only folders with the output marker are replaced."""
    out = workdir / "notes"
    (out / "keep").mkdir(parents=True)
    (out / "notes.txt").write_text("important")
    (out / "keep" / "a.txt").write_text("x")
    before = snapshot(workdir)
    for argv in (["run", "tiny.yaml", "--no-plots", "--quiet"],
                 ["compare", "tiny.yaml", "--seeds", "1", "--planners", "astar"]):
        code, _, err = cli([*argv, "--out", "notes", "--force"])
        assert code == 2, err
        assert "was not written by uascollab" in err and OUTPUT_MARKER in err
        assert snapshot(workdir) == before


def test_non_empty_folder_kept_without_force(workdir: Path) -> None:
    before = snapshot(workdir)
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "sub"])
    assert code == 2 and "use --force" in err
    assert snapshot(workdir) == before


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_temporary_folder_removed_on_signal(workdir: Path, sig: signal.Signals) -> None:
    before = snapshot(workdir)
    previous = signal.getsignal(signal.SIGTERM)
    # Python's own SIGINT handler, also when the test run inherited SIGINT ignored (a
    # background job of a shell without job control): the signal was then lost.
    sigint = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt) as info, atomic_output_dir("fresh") as tmp:
            (tmp / "partial.bin").write_bytes(b"x" * 100)
            os.kill(os.getpid(), sig)
    finally:
        signal.signal(signal.SIGINT, sigint)
    assert isinstance(info.value, Terminated) == (sig == signal.SIGTERM)
    assert snapshot(workdir) == before  # no "fresh", no hidden .fresh.tmp-*
    assert signal.getsignal(signal.SIGTERM) is previous  # handler restored


def test_sigterm_during_run_exits_143_and_cleans(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import uascollab.sim.artifacts as artifacts

    real = artifacts.write_run_outputs

    def write_then_die(result: object, folder: Path, **kw: object) -> None:
        real(result, folder, **kw)  # type: ignore[arg-type]
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(artifacts, "write_run_outputs", write_then_die)
    before = snapshot(workdir)
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "fresh"])
    assert code == 143 and "terminated" in err
    assert snapshot(workdir) == before


def test_check_output_dir_library_errors(workdir: Path) -> None:
    with pytest.raises(OutputDirError, match="current folder"):
        check_output_dir(".", True)
    with pytest.raises(OutputDirError, match="not a folder"):
        check_output_dir("notes.txt/x", True)
    check_output_dir("new/deeper", False)  # creatable: fine, and nothing created
    assert not (workdir / "new").exists()


@pytest.mark.parametrize("dangling", [False, True])
def test_an_out_that_is_a_symbolic_link_is_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], dangling: bool
) -> None:
    """A link to a folder was replaced by a real folder (the user's link left aside as a
    hidden ``.lnk.old-*``); a dangling one failed after the whole evaluation, naming the
    temporary path (an audit)."""
    from uascollab.cli import main

    target = tmp_path / "real"
    if not dangling:
        target.mkdir()
    link = tmp_path / "lnk"
    link.symlink_to(target)
    for argv in (["intent-eval", "/nonexistent-but-checked-later.txt"],
                 ["run", "paper", "--no-plots"]):  # fmt: skip
        assert main([*argv, "--out", str(link), "--force"]) == 2
        err = capsys.readouterr().err
        assert "is a symbolic link (to" in err and str(target) in err, err
        assert link.is_symlink() and sorted(p.name for p in tmp_path.iterdir()) == (
            ["lnk"] if dangling else ["lnk", "real"])


def _chattr(flag: str, p: Path) -> bool:
    import subprocess

    try:
        return subprocess.run(["chattr", flag, str(p)], capture_output=True).returncode == 0
    except OSError:
        return False


@pytest.mark.parametrize("flag", ["+i", "+a"])
def test_an_immutable_out_is_refused_before_the_work(
    workdir: Path, flag: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--out`` an immutable (``chattr +i``) or append-only folder with ``--force``
    failed only at the final rename, after the whole run (an audit)."""
    import uascollab.sim

    out = workdir / "locked"
    out.mkdir()
    (out / "old.txt").write_text("old")
    (out / OUTPUT_MARKER).write_text("an earlier output")
    if not _chattr(flag, out):
        pytest.skip("chattr is not permitted here")
    try:
        def boom(*a: object, **k: object) -> None:
            raise AssertionError("the simulation started before the check")

        monkeypatch.setattr(uascollab.sim, "simulate", boom)
        before = snapshot(workdir)
        code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "locked",
                            "--force"])
        assert code == 2, err
        assert "cannot be replaced: it is marked immutable or append-only" in err, err
        assert snapshot(workdir) == before
    finally:
        _chattr("-" + flag[1], out)


def test_a_mount_point_out_is_refused(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A mount point cannot be renamed: refused before the work, not at the end."""
    out = workdir / "mnt"
    out.mkdir()
    real_ismount = os.path.ismount
    monkeypatch.setattr(os.path, "ismount",
                        lambda p: Path(p).absolute() == out or real_ismount(p))  # fmt: skip
    with pytest.raises(OutputDirError, match="it is a mount point"):
        check_output_dir(out, True)
    with pytest.raises(OutputDirError, match="it is a mount point"):
        check_output_dir("mnt", False)  # empty, still replaced by a rename at the end


def test_a_folder_of_another_user_in_a_sticky_folder_is_refused(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """In a sticky folder (``/tmp``) only the owner of a folder or of the sticky folder
    may rename it."""
    from uascollab.outdir import replace_blocker

    sticky = workdir / "shared"
    (sticky / "theirs").mkdir(parents=True)
    sticky.chmod(0o1777)
    me = os.stat(sticky).st_uid
    monkeypatch.setattr(os, "geteuid", lambda: me + 12345)  # neither owns them
    assert "another user in a sticky folder" in (replace_blocker(sticky / "theirs") or "")
    sticky.chmod(0o777)
    assert replace_blocker(sticky / "theirs") is None


@pytest.mark.parametrize("force", [False, True])
def test_a_folder_filled_during_the_run_is_not_replaced_without_force(
    workdir: Path, force: bool
) -> None:
    """``run --out race`` checked that ``race`` was new at the start; a user (or a second
    run) filled it meanwhile, and the end of the run deleted those files without
    ``--force`` (an audit)."""
    out = workdir / "race"
    if force:
        out.mkdir()
        (out / "old.txt").write_text("old")
        (out / OUTPUT_MARKER).write_text("an earlier output")
    import contextlib

    with pytest.raises(OutputDirError) if not force else contextlib.nullcontext():
        with atomic_output_dir(out, force=force) as tmp:
            (tmp / "metrics.json").write_text("{}")
            out.mkdir(exist_ok=True)
            (out / "notes.txt").write_text("user notes")  # meanwhile
    if force:  # asked for: replaced
        assert sorted(p.name for p in out.iterdir()) == [OUTPUT_MARKER, "metrics.json"]
    else:
        assert (out / "notes.txt").read_text() == "user notes"
        kept = workdir / "race-2"
        assert (kept / "metrics.json").exists()
    assert not [p for p in workdir.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


def test_a_file_put_at_the_out_path_during_the_run_is_kept(workdir: Path) -> None:
    out = workdir / "res"
    with pytest.raises(OutputDirError, match="not a folder appeared"):
        with atomic_output_dir(out, force=True) as tmp:
            (tmp / "a.txt").write_text("a")
            out.write_text("a user's file")
    assert out.read_text() == "a user's file" and (workdir / "res-2" / "a.txt").exists()


def test_a_folder_filled_while_the_run_simulates_keeps_the_results(
    workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Filled during the simulation (a second run with the same --out), the folder was
    refused at the end, "folder exists and is not empty", and the results were lost."""
    import uascollab.sim

    real = uascollab.sim.simulate

    def filling(*a: object, **k: object) -> object:
        (workdir / "race").mkdir()
        (workdir / "race" / "notes.txt").write_text("mine")
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(uascollab.sim, "simulate", filling)
    code, _, err = cli(["run", "tiny.yaml", "--no-plots", "--quiet", "--out", "race"])
    assert code == 2 and "the results are in" in err and "race-2" in err, err
    assert (workdir / "race" / "notes.txt").read_text() == "mine"
    assert (workdir / "race-2" / "metrics.json").exists()
    with pytest.raises(OutputDirError, match="not empty"):  # not late: refused up front
        with atomic_output_dir(workdir / "race", force=False):
            pass

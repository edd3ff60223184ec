"""The command line's contract: exit codes, crash logs, logging, escaping, project files."""

from __future__ import annotations

import argparse
import io
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml
from hardening_helpers import cli, tiny_doc, write_yaml
from rich.console import Console

import uascollab
from uascollab.cli import EXIT_INTERNAL, build_parser

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("exc", [RuntimeError, MemoryError, RecursionError])
def test_internal_error_exits_3_with_a_log_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, exc: type[BaseException]
) -> None:
    import uascollab.commands.validate as validate

    def crash(args: argparse.Namespace) -> int:
        raise exc("a bug deep inside")

    monkeypatch.setattr(validate, "run", crash)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    code, out, err = cli(["validate", "paper"])
    assert code == EXIT_INTERNAL == 3
    assert "Traceback" not in out + err and "a bug deep inside" not in err
    assert err.count("\n") == 1 and "report it" in err
    logs = list(tmp_path.glob("uascollab-error-*.log"))
    assert len(logs) == 1 and str(logs[0]) in err
    text = logs[0].read_text()
    assert "Traceback (most recent call last)" in text and f"{exc.__name__}: a bug" in text
    assert "command: uascollab validate paper" in text


def test_bad_input_exits_2_and_usage_errors_too(tmp_path: Path) -> None:
    assert cli(["validate", str(tmp_path / "missing.yaml")])[0] == 2
    assert cli(["run", "--planner", "nope"])[0] == 2
    assert cli(["no-such-command"])[0] == 2
    assert cli([])[0] == 2


def test_python_dash_m_uascollab() -> None:
    res = subprocess.run([sys.executable, "-m", "uascollab", "--version"], capture_output=True,
                         text=True, check=False, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0 and res.stdout.strip() == f"uascollab {uascollab.__version__}"


def _all_parsers(
    p: argparse.ArgumentParser, prefix: str = ""
) -> dict[str, argparse.ArgumentParser]:
    out = {}
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out[f"{prefix}{name}"] = sub
                out.update(_all_parsers(sub, f"{prefix}{name} "))
    return out


def _options(p: argparse.ArgumentParser) -> dict[str, object]:
    """Every option of ``p`` and its sub-commands, with what it stores and its default."""
    out: dict[str, object] = {}
    for name, sub in {"": p, **_all_parsers(p)}.items():
        for a in sub._actions:
            if not isinstance(a, argparse._SubParsersAction):
                out[f"{name}|{'/'.join(a.option_strings) or a.dest}"] = (
                    a.dest, repr(a.default), a.nargs, tuple(a.choices or ()))
    return out


def test_the_command_table_is_what_the_modules_register() -> None:
    """cli.COMMANDS (which module to import for a command) against the full parser."""
    from uascollab.cli import COMMANDS

    full = build_parser()
    top = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    assert list(top.choices) == list(COMMANDS)
    for command in COMMANDS:
        lazy = build_parser([command, "x"])
        choices = next(a for a in lazy._actions
                       if isinstance(a, argparse._SubParsersAction)).choices
        assert command in choices
        want = {k: v for k, v in _options(full).items()
                if k.startswith("|") or k.split("|")[0].split(" ")[0] in choices}
        assert _options(lazy) == want, command


@pytest.mark.parametrize(("argv", "expected"), [
    (["intent-eval", "x.txt"], "intent-eval"),
    (["-v", "-q", "sweep-report", "d"], "sweep-report"),
    (["--help", "run"], None),
    (["-h"], None),
    (["--version"], None),
    (["no-such-command"], None),
    ([], None),
    (["--", "run"], None),
])
def test_requested_command(argv: list[str], expected: str | None) -> None:
    from uascollab.cli import requested_command

    assert requested_command(argv) == expected


def test_a_command_imports_only_its_own_module() -> None:
    """``uascollab intent-eval`` used to import every command (the planners, the sweep
    and Dask glue, the fleet): 1.3-1.8 s before anything ran."""
    code = (
        "import sys\n"
        "from uascollab.cli import build_parser\n"
        "build_parser(['intent-eval', 'x.txt']).parse_args(['intent-eval', 'x.txt'])\n"
        "print(sorted(m for m in sys.modules if m.startswith('uascollab.commands.')))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    loaded = res.stdout.strip()
    assert "uascollab.commands.intent_eval" in loaded
    for other in ("run", "sweep", "fleet", "compare", "petri"):
        assert f"uascollab.commands.{other}'" not in loaded, other


def test_every_command_takes_v_and_q() -> None:
    parsers = _all_parsers(build_parser())
    assert {"run", "validate", "sweep", "scenario list", "intent-eval", "compare"} <= set(parsers)
    for name, p in parsers.items():
        assert {"-v", "-q"} <= set(p._option_string_actions), name


def test_verbosity_levels(tmp_path: Path) -> None:
    p = write_yaml(tmp_path / "s.yaml", tiny_doc())
    _, _, err = cli(["validate", str(p), "-vv"])
    assert "uascollab: DEBUG: read scenario file" in err
    _, _, err = cli(["-v", "validate", str(p)])
    assert "DEBUG" not in err
    _, _, err = cli(["validate", str(p)])
    assert "uascollab:" not in err
    code, _, err = cli(["run", str(p), "--no-plots", "-q", "-v", "--out", str(tmp_path / "o")])
    assert code == 0 and "INFO: wrote" in err


def test_markup_in_user_names_is_printed_literally(tmp_path: Path) -> None:
    doc = tiny_doc()
    doc["name"] = "[bold red]x[/] [/]"
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, out, err = cli(["run", str(p), "--no-plots", "--quiet", "--out", str(tmp_path / "o")])
    assert code == 0, err
    assert "[bold red]x[/] [/]" in out


def test_intent_eval_help_prints_single_percent_signs() -> None:
    code, out, _ = cli(["intent-eval", "--help"])
    assert code == 0
    assert "10%..90%" in " ".join(out.split()) and "%%" not in out


def test_compare_table_keeps_metric_names_whole_at_80_columns() -> None:
    from uascollab.commands.compare import COMPARED, comparison_table

    PLANNERS = ("mdp", "astar", "tdastar", "stochastic-mdp")

    summary = {p: {f"{m}_{k}": 1234.5678 for m in COMPARED for k in ("mean", "worst")}
               for p in PLANNERS}
    console = Console(width=80, record=True, file=io.StringIO())
    console.print(comparison_table(summary, list(COMPARED), "t"))
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "…" not in text
    for name in (*COMPARED, *PLANNERS):
        assert name in text


def test_license_and_citation() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"]["text"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "MIT"
    assert cff["version"] == meta["version"]
    assert {"message", "title", "authors"} <= set(cff)
    assert "Safe Human-UAS Collaboration" in cff["preferred-citation"]["title"]


def test_readme_states_the_exit_codes() -> None:
    text = " ".join((ROOT / "README.md").read_text().split())
    assert re.search(r"Exit codes: 0 success, 1 .*, 2 bad input.*, 3 an internal error", text)
    assert "--force" in text and "current folder" in text


def test_ctrl_c_while_the_commands_load_is_130_without_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Building the parser imports every command (scipy and all, about a second): a
    Ctrl-C there used to escape main() as a raw traceback."""
    import uascollab.cli as cli_module

    def interrupted(argv: object = None) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_module, "build_parser", interrupted)
    assert cli_module.main(["run", "paper"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "interrupted"


def test_the_console_script_freezes_the_collector_after_main(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The interpreter's last garbage collection took 1.0-1.4 s after intent-eval; the
    console entry freezes the objects once main() has returned, and returns its code."""
    import gc

    import uascollab.cli as cli_module

    calls: list[str] = []
    monkeypatch.setattr(cli_module, "main", lambda: calls.append("main") or 7)
    monkeypatch.setattr(gc, "freeze", lambda: calls.append("freeze"))
    assert cli_module.console_main() == 7
    assert calls == ["main", "freeze"]
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"uascollab": "uascollab.cli:console_main"}
    assert "console_main()" in (ROOT / "src/uascollab/__main__.py").read_text()


def _tiny_recording(path: Path) -> Path:
    """Walkers between the corners of a 12 m square (enough for intent-eval)."""
    corners = [(0.0, 0.0), (12.0, 0.0), (12.0, 12.0), (0.0, 12.0)]
    lines, pid = [], 0
    for a in range(4):
        for b in range(4):
            for copy in range(2 if a != b else 0):
                pid += 1
                (x0, y0), (x1, y1) = corners[a], corners[b]
                lines += [f"{10 * j}\t{pid}\t{x0 + (x1 - x0) * j / 24:.3f}\t"
                          f"{y0 + 0.3 * copy + (y1 - y0) * j / 24:.3f}" for j in range(25)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run_cli(args: list[str], tmp_path: Path, **kwargs: object) -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT / "src"), "HOME": str(tmp_path),
           **kwargs.pop("env", {})}  # type: ignore[dict-item]
    return subprocess.run([sys.executable, "-m", "uascollab", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, check=False, **kwargs)  # type: ignore[call-overload]


def test_an_ascii_only_terminal_gets_question_marks_not_exit_3(tmp_path: Path) -> None:
    """intent-eval's tables hold non-ASCII characters: with PYTHONIOENCODING=ascii the
    command failed (UnicodeEncodeError, exit 3) after writing its folder."""
    rec = _tiny_recording(tmp_path / "w.txt")
    res = _run_cli(["intent-eval", str(rec), "--out", "o"], tmp_path,
                   env={"PYTHONIOENCODING": "ascii"})
    assert res.returncode == 0, res.stderr
    assert "internal error" not in res.stderr and "best model vs best baseline" in res.stdout


def test_a_full_disk_on_standard_output_is_exit_2(tmp_path: Path) -> None:
    with open("/dev/full", "w") as full:
        res = subprocess.run([sys.executable, "-m", "uascollab", "scenario", "list"],
                             cwd=tmp_path, stdout=full, stderr=subprocess.PIPE, text=True,
                             env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT / "src")},
                             check=False)  # fmt: skip
    assert res.returncode == 2
    assert res.stderr.strip() == "error: cannot write the output: No space left on device"


@pytest.mark.parametrize("args", [["petri", "check", "paper", "--limit", "10"],
                                  ["scenario", "list"]])
def test_a_closed_standard_output_is_exit_2(tmp_path: Path, args: list[str]) -> None:
    """Started with ``>&-``, every command crashed at the final flush
    (``AttributeError: 'NoneType' object has no attribute 'flush'``, exit 1)."""
    res = subprocess.run([sys.executable, "-m", "uascollab", *args], cwd=tmp_path,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT / "src")},
                         preexec_fn=lambda: os.close(1), check=False)
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip() == "error: cannot write the output: standard output is closed"


def test_a_reader_that_left_gives_141_from_rich_output_too(tmp_path: Path) -> None:
    """rich answers a broken pipe with SystemExit(1); the documented code is 141."""
    rec = _tiny_recording(tmp_path / "w.txt")
    proc = subprocess.Popen([sys.executable, "-m", "uascollab", "intent-eval", str(rec),
                             "--out", "o"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE,
                            env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT / "src")})
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader leaves before the first table
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err


def test_control_characters_in_messages_are_escaped_and_long_ones_cut(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from uascollab.cli import MAX_MESSAGE_CHARS, main, printable_message

    name = tmp_path / "\x1b[31mred.txt"
    assert main(["intent-eval", str(name), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\\x1b[31mred.txt" in err
    long = "x" * 100_000
    cut = printable_message(f"model {long!r} unknown")
    assert len(cut) < MAX_MESSAGE_CHARS + 60 and cut.startswith("model 'xxx")
    assert cut.endswith("' unknown") and "characters ...]" in cut
    assert main(["intent-eval", str(_tiny_recording(tmp_path / "w.txt")), "--models", long,
                 "--out", str(tmp_path / "o")]) == 2  # fmt: skip
    assert len(capsys.readouterr().err) < MAX_MESSAGE_CHARS + 100


def test_an_invalid_mplbackend_is_exit_2_naming_the_variable(tmp_path: Path) -> None:
    """matplotlib raises ValueError on import for an unknown MPLBACKEND: that was exit 3
    ("internal error") after the run had been computed. A command that draws nothing is
    not affected."""
    rec = _tiny_recording(tmp_path / "w.txt")
    res = _run_cli(["intent-eval", str(rec), "--out", "o"], tmp_path,
                   env={"MPLBACKEND": "nonsense"})
    assert res.returncode == 2, res.stderr
    assert "MPLBACKEND='nonsense' is not a matplotlib backend" in res.stderr
    assert "internal error" not in res.stderr
    assert not (tmp_path / "o").exists()
    ok = _run_cli(["scenario", "list"], tmp_path, env={"MPLBACKEND": "nonsense"})
    assert ok.returncode == 0, ok.stderr


def test_validate_never_prints_a_files_escape_sequences(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A UAS named ``"u\\e[2J1"`` (YAML's escape for ESC) cleared the terminal: validate
    printed the names of a fleet's UAS as they were."""
    from uascollab.cli import main

    assert main(["scenario", "export", "paper-fleet"]) == 0
    text = capsys.readouterr().out
    assert "{name: uas-a," in text
    f = tmp_path / "fleet.yaml"
    f.write_text(text.replace("{name: uas-a,", '{name: "u\\e[2J1",'))
    # control characters in a name are now refused, and the message is escaped too
    assert main(["validate", str(f)]) == 2
    captured = capsys.readouterr()
    out = captured.out + captured.err
    assert "\x1b" not in out and "contains the control character '\\x1b'" in out


def _help_text(argv: list[str], capsys: pytest.CaptureFixture[str], script: Path | None = None
               ) -> str:
    """What ``--help`` prints, in this process (a script is run as ``__main__``)."""
    import runpy

    from uascollab.cli import main

    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        if script is None:
            main(argv)
            raise SystemExit(0)
        old_argv = sys.argv
        sys.argv = [str(script), *argv]
        try:
            runpy.run_path(str(script), run_name="__main__")
        finally:
            sys.argv = old_argv
    assert stop.value.code in (0, None), argv
    return capsys.readouterr().out


def test_every_benchmark_has_its_thin_script_and_is_in_the_help(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """docs/CONVENTIONS.md: ``benchmarks/bench_<name>.py`` is a thin script calling
    ``uascollab.bench.<name>`` (``bench fleet`` had none, and the help left out intent)."""
    from uascollab.commands.bench import BENCHMARKS

    for name in BENCHMARKS:
        script = ROOT / "benchmarks" / f"bench_{name}.py"
        assert script.is_file(), script
        assert f"uascollab.bench.{name}" in script.read_text()
        options = set(re.findall(r"--[a-z][a-z-]*", _help_text(["--help"], capsys, script)))
        cli_help = _help_text(["bench", name, "--help"], capsys)
        assert options and options == set(re.findall(r"--[a-z][a-z-]*", cli_help)), name
    top = _help_text(["--help"], capsys)
    assert f"run a benchmark ({', '.join(BENCHMARKS)})" in " ".join(top.split())


def test_a_deprecated_layout_warning_is_one_line_without_our_source(tmp_path: Path) -> None:
    """Python's default display showed ``.../scenario/loader.py:425: ScenarioFormatWarning``
    and a line of our code; now it is one log line, which ``-q`` hides."""
    exported = _run_cli(["scenario", "export", "paper"], tmp_path)
    doc = yaml.safe_load(exported.stdout)
    doc["planner"].update(doc.pop("clock"))  # the layout before the stage blocks
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(doc))
    res = _run_cli(["validate", "old.yaml"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stderr.startswith("uascollab: WARNING: old.yaml: deprecated scenario layout")
    assert "planner.dt -> clock.dt" in res.stderr and ".py" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    quiet = _run_cli(["-q", "validate", "old.yaml"], tmp_path)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_a_disabled_progress_bar_writes_nothing() -> None:
    """rich before 14.1 printed a blank line when a disabled Progress stopped on a console
    that is not a terminal (a log began with an empty line with rich 13.7)."""
    from uascollab.commands.progress import ProgressBar

    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=False)
    with ProgressBar(console=console, disable=True) as bar:
        bar.update(bar.add_task("x", total=3), advance=3)
    assert buffer.getvalue() == ""


def test_no_help_text_shows_a_doubled_percent_sign() -> None:
    """argparse %-formats argument help but not a description (unless it holds
    ``%(prog)``): ``sweep-report --help`` printed "95%% Wilson intervals"."""
    import importlib

    from uascollab.cli import _subparsers, build_parser
    from uascollab.commands.bench import BENCHMARKS

    parsers = [build_parser(), *_subparsers(build_parser())]
    for name in BENCHMARKS:  # each benchmark's own parser too
        bench = argparse.ArgumentParser(prog=f"uascollab bench {name}",
                                        description=BENCHMARKS[name])
        importlib.import_module(f"uascollab.bench.{name}").add_arguments(bench)
        parsers.append(bench)
    assert len(parsers) > 20
    for parser in parsers:
        text = parser.format_help()
        assert "%%" not in text, (parser.prog, text[text.index("%%") - 60:][:120])


def test_quiet_hides_other_libraries_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    """``-q`` is errors only on stderr, but a third-party warning (matplotlib's "Glyph
    ... missing from font(s)" for a CJK or emoji name in a figure, eleven of them in a
    run) was printed with the line of our source that triggered it."""
    import logging
    import warnings

    from uascollab.cli import _logging_to_stderr

    for level, shown in ((logging.ERROR, False), (logging.WARNING, True)):
        seen: list[str] = []
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            # Python's display, as the CLI finds it (pytest records warnings instead)
            monkeypatch.setattr(warnings, "showwarning",
                                lambda message, *rest, seen=seen: seen.append(str(message)))
            with _logging_to_stderr(level):
                warnings.warn("Glyph 20154 missing from font(s) DejaVu Sans.", UserWarning,
                              stacklevel=1)
        assert (seen == ["Glyph 20154 missing from font(s) DejaVu Sans."]) == shown, level


def test_intent_eval_imports_no_module_it_does_not_use(tmp_path: Path) -> None:
    """A whole ``uascollab intent-eval`` run (scoring, tables, figure) without pandas
    (pyarrow imported it on the first ``pa.array``: 0.2-0.5 s), scipy.optimize (only the
    fits of ``--fit-on`` need it), scipy.sparse (walled maps only) and uascollab.config
    with pydantic (the online estimator's defaults): each of them was loaded before."""
    from uascollab.bench.intent import synthetic_recording

    path = synthetic_recording(tmp_path / "walkers.txt", n_pedestrians=30, seed=1)
    # scipy.special (which intent-eval needs) loads scipy.sparse itself in scipy 1.11 (not
    # in 1.17): what it loads alone is not counted
    code = (
        "import sys\n"
        "import scipy.special\n"
        "base = set(sys.modules)\n"
        "from uascollab.cli import main\n"
        f"code = main(['-q', 'intent-eval', {str(path)!r}, '--out', {str(tmp_path / 'o')!r}])\n"
        "print(code, sorted(m for m in set(sys.modules) - base if m.split('.')[0] in "
        "('pandas', 'pydantic') or m.startswith(('scipy.optimize', 'scipy.sparse', "
        "'uascollab.config'))))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env={**os.environ, "MPLBACKEND": "agg"})
    assert res.stdout.strip().splitlines()[-1] == "0 []"
    assert (tmp_path / "o" / "intent_eval.png").is_file()
    assert (tmp_path / "o" / "intentions.parquet").is_file()

"""The command line's contract: exit codes, crash logs, logging, escaping, project files."""

from __future__ import annotations

import argparse
import io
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

    def interrupted() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_module, "build_parser", interrupted)
    assert cli_module.main(["run", "paper"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "interrupted"

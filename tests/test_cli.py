"""The command line's study options and the subcommands ranking, tradeoff and case-figure."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from kiteguard.analysis.cli import _execution, _parser, main
from kiteguard.analysis.runs.execution import DEFAULT_EXECUTION, ExecutionOptions

STUDY_COMMANDS = {  # every command that runs a study, with its required arguments
    "ss": ["ss", "nominal", "--out", "d"],
    "mc": ["mc", "nominal", "--out", "d"],
    "evaluate": ["evaluate", "test_ss", "--out", "d"],
    "mechanism": ["mechanism", "study"],
    "study": ["study", "paper", "--out", "d"],
}


@pytest.mark.parametrize("command", sorted(STUDY_COMMANDS))
def test_every_study_command_takes_the_one_set_of_execution_defaults(
        command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert _execution(_parser().parse_args(STUDY_COMMANDS[command])) == DEFAULT_EXECUTION
    with pytest.raises(SystemExit):
        main([command, "--help"])
    shown = " ".join(capsys.readouterr().out.split())
    assert f"(default: {DEFAULT_EXECUTION.execution})" in shown
    assert "local worker processes (default: all cores)" in shown


@pytest.mark.parametrize("command", sorted(STUDY_COMMANDS))
def test_the_execution_options_given_reach_the_study(command: str) -> None:
    given = ["--workers", "3", "--timeout", "5", "--execution", "fmu"]
    expected = ExecutionOptions(execution="fmu", workers=3, timeout=5.0)
    if command in ("ss", "mc", "evaluate"):  # mechanism and study always resume
        given.append("--resume")
        expected = replace(expected, resume=True)
    assert _execution(_parser().parse_args([*STUDY_COMMANDS[command], *given])) == expected
    scheduler = _parser().parse_args([*STUDY_COMMANDS[command], "--scheduler", "tcp://h:1"])
    assert _execution(scheduler) == replace(DEFAULT_EXECUTION, scheduler="tcp://h:1")


@pytest.mark.parametrize(("argv", "message"), [
    (["ranking", "t.json", "--out", "d", "--p-f", "often"],
     "argument --p-f: invalid float value: 'often'"),
    (["ranking", "--out", "d"], "the following arguments are required: table"),
    (["tradeoff", "--out", "d", "paper=ss_only"],
     "argument PROFILE=SS_DIR:MC_DIR: 'paper=ss_only' names no SS_DIR:MC_DIR pair after its '='"),
    (["tradeoff", "--out", "d"], "the following arguments are required: PROFILE=SS_DIR:MC_DIR"),
    (["case-figure", "test_ss", "--out", "f.png"],
     "the following arguments are required: --predictor"),
    (["case-figure", "test_ss", "--predictor", "threshold:0.1", "--out", "f.png", "--id", "x"],
     "argument --id: invalid int value: 'x'"),
    (["mc", "nominal", "--out", "d", "--workers", "2", "--scheduler", "tcp://h:1"],
     "argument --scheduler: not allowed with argument --workers"),
    (["study", "paper", "--out", "d", "--resume"], "unrecognized arguments: --resume"),
])
def test_a_wrong_option_exits_2_and_says_what_is_wrong(
        argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: kiteguard ") and f"error: {message}\n" in err


def test_inputs_that_are_no_study_exit_2_with_one_error_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ss, mc = tmp_path / "ss", tmp_path / "mc"
    assert main(["tradeoff", "--out", str(tmp_path / "out"), f"p={ss}:{mc}"]) == 2
    assert main(["case-figure", str(ss), "--predictor", "none",
                 "--out", str(tmp_path / "f.png")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and all(line.startswith("error: ") for line in lines)
    assert "summary.json" in lines[0] and "summary.json" in lines[1]
    assert not (tmp_path / "out").exists()

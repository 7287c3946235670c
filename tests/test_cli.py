"""The `duet` command line: its layout, its help, and how it reports bad input and bugs.

Bad input (a `DuetError`, or an argument argparse rejects) is one line on stderr and exit status
2; any other exception keeps its traceback. The commands that depend on the working directory
run as subprocesses of the installed `duet` script, whose sys.path holds no working directory.
"""

import argparse
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import duet_envs
from duet_envs.cli import build_parser, info, main
from duet_envs.cli.args import HelpFormatter
from duet_envs.errors import DuetError, DuetValueError

ROOT = Path(__file__).resolve().parents[1]
DUET_SCRIPT = Path(sys.executable).with_name("duet")


def duet(*args: str, cwd: Path, pythonpath: str | None = None) -> subprocess.CompletedProcess:
    """Run the `duet` console script (as a user would) in `cwd`."""
    if not DUET_SCRIPT.exists():
        pytest.skip("the duet console script is not installed next to this Python")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MUJOCO_GL"] = env.get("MUJOCO_GL", "egl")
    if pythonpath is not None:
        env["PYTHONPATH"] = pythonpath
    return subprocess.run([str(DUET_SCRIPT), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def readme_custom_policy() -> tuple[str, str]:
    """The README's custom-policy example: the code of my_policy.py, and the command it runs with."""
    section = (ROOT / "README.md").read_text().split("## Evaluating a policy", 1)[1].split("\n## ", 1)[0]
    command = re.search(r"`(duet eval [^`]*--policy my_policy:Clap[^`]*)`", section).group(1)
    code = re.search(r"```python\n(.*?class Clap.*?)```", section, re.S).group(1)
    return code, command


def test_the_readmes_custom_policy_runs_exactly_as_written(tmp_path):
    code, command = readme_custom_policy()
    assert "save it as `my_policy.py`" in (ROOT / "README.md").read_text()
    (tmp_path / "my_policy.py").write_text(code)
    argv = shlex.split(command)
    assert argv[0] == "duet"
    result = duet(*argv[1:], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "policy: my_policy:Clap" in result.stdout and "| BoardTilting |" in result.stdout


def test_builtin_names_are_not_shadowed_by_the_working_directory(tmp_path):
    # A project of the user's own with a `policies` package and an `expert` directory, on PYTHONPATH.
    (tmp_path / "policies").mkdir()
    (tmp_path / "policies" / "__init__.py").write_text("raise RuntimeError('the local policies package ran')\n")
    (tmp_path / "expert").mkdir()
    result = duet("eval", "--task", "BoardTilting", "--policy", "expert", "--episodes", "1", "--quiet",
                  cwd=tmp_path, pythonpath=".")
    assert result.returncode == 0, result.stderr
    assert "| BoardTilting |" in result.stdout and "100 %" in result.stdout


def test_a_directory_named_like_a_builtin_is_a_run_when_given_as_a_path(tmp_path, monkeypatch):
    from duet_envs import policy

    (tmp_path / "fake_act_loader.py").write_text(
        "from duet_envs.policy import HoldPolicy\n\n"
        "def make_policy(task, path):\n    p = HoldPolicy(task)\n    p.path = path\n    return p\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(policy, "ACT_RUN_LOADER", "fake_act_loader:make_policy")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "expert").mkdir()
    assert policy.resolve_policy("./expert", "BoardTilting").path == "./expert"
    assert not hasattr(policy.resolve_policy("expert", "BoardTilting"), "path")


def test_version(tmp_path):
    result = duet("--version", cwd=tmp_path)
    assert result.returncode == 0 and result.stdout == f"duet-envs {duet_envs.__version__}\n"
    module = subprocess.run([sys.executable, "-m", "duet_envs.cli", "--version"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120)
    assert module.returncode == 0 and module.stdout == f"duet-envs {duet_envs.__version__}\n"


def test_a_missing_attribute_is_one_line_naming_module_and_attribute(tmp_path):
    (tmp_path / "my_policy.py").write_text("class Clap:\n    pass\n")
    result = duet("eval", "--task", "BoardTilting", "--policy", "my_policy:Nope", "--episodes", "1", "--quiet",
                  cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"duet: error: policy 'my_policy:Nope': module 'my_policy' ({tmp_path / 'my_policy.py'}) "
        "has no attribute 'Nope'"]


def test_a_bug_in_a_policy_keeps_its_traceback(tmp_path):
    (tmp_path / "boom_policy.py").write_text(
        "class Boom:\n"
        "    def __init__(self, task):\n        pass\n\n"
        "    def reset(self, *, env, seed):\n        pass\n\n"
        "    def __call__(self, observation):\n        return 1 / 0\n")
    result = duet("eval", "--task", "BoardTilting", "--policy", "boom_policy:Boom", "--episodes", "1", "--quiet",
                  cwd=tmp_path)
    assert result.returncode not in (0, 2)
    assert "Traceback" in result.stderr and "boom_policy.py" in result.stderr
    assert "ZeroDivisionError" in result.stderr.splitlines()[-1]


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("not a directory")
    return str(path)


BAD_INPUT = [
    (["eval", "--task", "BoardTilting", "--seed", "-1"], "argument --seed: must be a non-negative integer, got '-1'"),
    (["eval", "--task", "BoardTilting", "--workers", "0"], "argument --workers: must be a positive integer, got '0'"),
    (["eval", "--task", "BoardTilting", "--episodes", "0"], "argument --episodes: must be a positive integer, got '0'"),
    (["eval", "--task", "BoardTilting", "--episodes", "two"], "argument --episodes: not an integer: 'two'"),
    (["eval", "--task", "Juggling"], "argument --task: unknown task 'Juggling'; known tasks: BoardTilting"),
    (["eval", "--task", "BoardTilting", "--out", "{file}"], "argument --out: {file} exists and is not a directory"),
    (["eval", "--task", "BoardTilting", "--policy", "nobody", "--episodes", "1", "--quiet"],
     "duet: error: unknown policy 'nobody': not one of ['expert', 'random', 'zero']"),
    (["eval", "--task", "BoardTilting", "--policy", "no_such_module_here:Clap", "--episodes", "1", "--quiet"],
     "duet: error: policy 'no_such_module_here:Clap': no module named 'no_such_module_here' (looked in"),
    (["eval", "--task", "BoardTilting", "--policy", "g1=expert", "--episodes", "1", "--quiet"],
     "a decentralised policy needs one policy per agent ['g1', 'vega1'], got ['g1']"),
    (["eval", "--task", "BoardTilting", "--video"], "duet: error: --video needs --out"),
    (["leaderboard", "--entry", "zero", "--seed", "-1"], "argument --seed: must be a non-negative integer"),
    (["leaderboard", "--entry", "zero", "--task", "Juggling"], "argument --task: unknown task 'Juggling'"),
    (["leaderboard", "--entry", "zero", "--out", "{file}"], "argument --out: {file} exists and is not a directory"),
    (["demos", "record", "--task", "BoardTilting", "--episodes", "0", "--out", "{tmp}/d.hdf5"],
     "argument --episodes: must be a positive integer, got '0'"),
    (["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--seed", "-1", "--out", "{tmp}/d.hdf5"],
     "argument --seed: must be a non-negative integer, got '-1'"),
    (["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--image-size", "-1", "--out", "{tmp}/d.hdf5"],
     "argument --image-size: must be a non-negative integer, got '-1'"),
    (["demos", "record", "--task", "BoardTilting", "--source", "human", "--episodes", "1", "--image-size", "0",
      "--recording-dir", "{tmp}/raw", "--out", "{tmp}/d.hdf5"],
     "duet: error: --recording-dir writes the head cameras' frames, which --image-size 0 does not render"),
    (["demos", "record", "--task", "Juggling", "--episodes", "1", "--out", "{tmp}/d.hdf5"],
     "argument --task: unknown task 'Juggling'"),
    (["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--out", "{tmp}"],
     "argument --out: {tmp} is a directory"),
    (["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--out", "{file}"],
     "duet: error: {file} exists; pass --overwrite to replace it"),
    (["demos", "info", "{tmp}/none.hdf5"], "duet: error: {tmp}/none.hdf5: no such dataset file"),
    (["demos", "export", "{tmp}/none.hdf5", "--out", "{tmp}"], "duet: error: --out: {tmp} exists; give a new directory"),
    (["demos", "export", "{tmp}/none.hdf5", "--format", "minari", "--out", "{tmp}/m"],
     "duet: error: {tmp}/none.hdf5: no such dataset file"),
    (["human", "simulate", "--task", "Juggling", "--out", "{tmp}/rec"], "argument --task: unknown task 'Juggling'"),
    (["human", "simulate", "--task", "BoardTilting", "--image-size", "0", "--out", "{tmp}/rec"],
     "argument --image-size: must be a positive integer, got '0'"),
    (["human", "process", "{tmp}", "--task", "BoardTilting", "--smooth", "4", "--out", "{tmp}/h.hdf5"],
     "argument --smooth: must be a positive odd integer, got '4'"),
    (["teleop", "--task", "Juggling", "--out", "{tmp}/t.hdf5"], "argument --task: unknown task 'Juggling'"),
    (["teleop", "--task", "BoardTilting", "--seed", "-1", "--out", "{tmp}/t.hdf5"],
     "argument --seed: must be a non-negative integer"),
    (["teleop", "--input", "{tmp}/none.jsonl", "--out", "{tmp}/t.hdf5"],
     "argument --input: {tmp}/none.jsonl: no such file"),
    (["effort"], "duet: error: give --paper, or --robot DATASET and --human SECONDS"),
    (["effort", "--robot", "{file}", "--human", "0"], "argument --human: must be a positive number, got '0'"),
    (["juggle"], "argument COMMAND: invalid choice: 'juggle'"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_status_2(argv, message, tmp_path, a_file, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    fill = {"tmp": str(tmp_path), "file": a_file}
    assert main([a.format(**fill) for a in argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert message.format(**fill) in lines[0]


def test_only_duet_errors_become_one_line(monkeypatch, capsys):
    def user_error(args):
        raise DuetValueError("a bad\nargument")

    def bug(args):
        raise ValueError("a bug")

    monkeypatch.setattr(info, "_cmd_tasks", user_error)
    assert main(["tasks"]) == 2
    assert capsys.readouterr().err == "duet: error: a bad argument\n"
    monkeypatch.setattr(info, "_cmd_tasks", bug)
    with pytest.raises(ValueError, match="a bug"):
        main(["tasks"])


def test_the_errors_that_report_bad_input_are_duet_errors():
    from duet_envs.datasets.reader import DatasetError
    from duet_envs.human.pipeline.recording import RecordingError

    assert issubclass(DuetValueError, DuetError) and issubclass(DuetValueError, ValueError)
    for cls in (DatasetError, RecordingError):
        assert issubclass(cls, DuetError) and issubclass(cls, ValueError)


def _parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from _parsers(sub)


def test_every_option_has_help_saying_its_default():
    formatter = HelpFormatter("duet")
    checked = 0
    for parser in _parsers(build_parser()):
        for action in parser._actions:
            if not action.option_strings or isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            assert action.help, f"{parser.prog} {action.option_strings[0]} has no help"
            if action.nargs != 0 and not action.required:
                assert "default" in formatter._get_help_string(action), \
                    f"{parser.prog} {action.option_strings[0]}: its help does not say its default"
            checked += 1
    assert checked > 50


def test_each_subcommand_has_its_own_help(capsys):
    for argv, usage in ((["human", "--help"], "usage: duet human"), (["human", "process", "--help"],
                        "usage: duet human process"), (["teleop", "--help"], "usage: duet teleop"),
                        (["demos", "record", "--help"], "usage: duet demos record")):
        assert main(argv) == 0
        assert capsys.readouterr().out.startswith(usage)
    # The modules' own main(argv) is `duet NAME ARGV...`.
    from duet_envs.cli import human, teleop

    assert human.main(["simulate", "--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: duet human simulate")
    assert teleop.main(["--seed", "-1", "--out", "t.hdf5"]) == 2
    assert capsys.readouterr().err.startswith("duet teleop: error: argument --seed: must be a non-negative integer")


def test_retarget_is_a_subcommand_and_a_module(tmp_path, capsys):
    import duet_envs.retarget

    assert main(["retarget", "--help"]) == 0
    assert "--time-scale" in capsys.readouterr().out
    assert duet_envs.retarget.main(["--help"]) == 0  # python -m duet_envs.retarget
    assert capsys.readouterr().out.startswith("usage: duet retarget")
    assert main(["retarget", str(tmp_path / "none.hdf5"), "--out", str(tmp_path / "r.hdf5")]) == 2
    assert capsys.readouterr().err.strip().endswith("none.hdf5: no such file (see `duet retarget --help`)")



@pytest.mark.parametrize("argv", [
    ["eval", "--task", "BoardTilting", "--policy", "zero", "--episodes", "1", "--out", "{file}/results"],
    ["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--out", "{file}/d.hdf5"],
    ["action-table", "--write", "{file}/action.md"],
])
def test_an_output_under_a_file_is_refused_before_any_work(tmp_path, capsys, argv):
    blocker = tmp_path / "results.json"
    blocker.write_text("{}")
    assert main([a.replace("{file}", str(blocker)) for a in argv]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    assert blocker.read_text() == "{}"


def _can_create_in(directory: str) -> bool:
    import tempfile

    try:
        tempfile.TemporaryFile(dir=directory).close()
    except OSError:
        return False
    return True


@pytest.mark.skipif(not os.path.isdir("/sys") or _can_create_in("/sys"),
                    reason="needs a directory that refuses new files even to this user (sysfs)")
def test_an_unwritable_output_is_refused_before_any_work(capsys):
    assert main(["eval", "--task", "BoardTilting", "--policy", "zero", "--episodes", "1",
                 "--out", "/sys/duet_results"]) == 2
    assert "cannot write under /sys" in capsys.readouterr().err

import subprocess
import sys

import pytest

from workbench.cli import COMMAND_MODULES, build_parser, main


def test_every_command_module_registers_a_subcommand():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert len(sub.choices) >= len(COMMAND_MODULES)


def test_user_error_prints_message_without_traceback_and_exits_2(capsys):
    status = main(["reproduce", "--experiment", "training-size", "--out", "/tmp/unused"])
    err = capsys.readouterr().err
    assert status == 2
    assert "did you mean 'training_size'" in err
    assert "Traceback" not in err


def test_console_entry_point_runs_as_module():
    out = subprocess.run([sys.executable, "-m", "workbench", "--version"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("workbench ")


def test_unknown_subcommand_is_rejected_by_argparse():
    with pytest.raises(SystemExit) as e:
        main(["no-such-command"])
    assert e.value.code == 2

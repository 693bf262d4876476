"""The ``sgoce`` dispatcher: usage, help, version, unknown commands."""

from __future__ import annotations

from sgoce_dist import cli


def test_no_command_is_a_usage_error_and_help_is_not(capsys):
    assert cli.main([]) == 2
    assert "usage: sgoce COMMAND" in capsys.readouterr().err
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in cli.COMMANDS)


def test_version_and_unknown_command(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("sgoce ")
    assert cli.main(["evolv"]) == 2
    assert "unknown command 'evolv'" in capsys.readouterr().err

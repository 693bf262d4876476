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


def test_a_reader_that_leaves_ends_the_command_quietly(monkeypatch, capfd):
    """`sgoce inspect RUN | head`: the write fails with EPIPE; no traceback, exit 1."""
    import types

    def main(argv):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setitem(cli.COMMANDS, "fake", ("fake_module", "test"))
    monkeypatch.setattr(cli.importlib, "import_module",
                        lambda name: types.SimpleNamespace(main=main))
    assert cli.main(["fake"]) == 1
    assert "Traceback" not in capfd.readouterr().err


def test_an_interrupt_outside_a_runs_handling_is_one_line_and_130(monkeypatch, capfd):
    """SIGINT while, e.g., a finished pipeline stage writes its report: exit 130 with one
    line, not a traceback."""
    import types

    def main(argv):
        raise KeyboardInterrupt

    monkeypatch.setitem(cli.COMMANDS, "fake", ("fake_module", "test"))
    monkeypatch.setattr(cli.importlib, "import_module",
                        lambda name: types.SimpleNamespace(main=main))
    assert cli.main(["fake"]) == 130
    err = capfd.readouterr().err
    assert err == "sgoce fake: interrupted\n"


def test_a_run_started_with_sigint_ignored_gets_ctrl_c_back_before_its_imports(monkeypatch):
    """A background job of a non-interactive shell inherits SIGINT ignored: ``evolve`` and
    ``resume`` restore the default handler before importing anything, other commands
    leave the inherited disposition alone."""
    import signal
    import types

    seen = {}

    def importer(name):
        seen[name] = signal.getsignal(signal.SIGINT)
        return types.SimpleNamespace(main=lambda argv: 0)

    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        monkeypatch.setattr(cli.importlib, "import_module", importer)
        assert cli.main(["validate", "x.toml"]) == 0
        assert seen[cli.COMMANDS["validate"][0]] is signal.SIG_IGN
        for name in ("evolve", "resume"):
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            assert cli.main([name]) == 0
            assert seen[cli.COMMANDS[name][0]] is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, old)

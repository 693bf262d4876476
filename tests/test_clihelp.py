"""Help texts: no reStructuredText markup, defaults shown where they mean something."""

from __future__ import annotations

import importlib

import pytest

from sgoce_dist.cli import COMMANDS
from sgoce_dist.clihelp import parser, plain


def test_plain_drops_literals_and_roles():
    assert plain("run ``sgoce evolve`` on :class:`~a.b.Coordinator` and :func:`x`") == \
        "run sgoce evolve on Coordinator and x"


def test_defaults_are_appended_only_where_useful():
    p = parser("sgoce t", "T.\n\nMore ``text``.")
    p.add_argument("--n", type=int, default=3, help="count")
    p.add_argument("--name", default=None, help="a name")
    p.add_argument("--flag", action="store_true", help="a flag")
    p.add_argument("--said", default=5, help="five (default: five)")
    text = p.format_help()
    assert "count (default: 3)" in text and "More text." in text
    assert "a name (default" not in text and "a flag (default" not in text
    assert text.count("default") == 2


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_help_is_plain(name, capsys):
    mod = importlib.import_module(COMMANDS[name][0])
    with pytest.raises(SystemExit) as e:
        mod.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "``" not in out and ":class:" not in out and out.startswith("usage: sgoce")

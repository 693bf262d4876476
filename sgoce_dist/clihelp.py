"""Help texts of the ``sgoce`` subcommands: plain text, with each option's default.

Subcommand modules describe themselves in their docstrings (reStructuredText, for the
code's readers); :func:`parser` shows them to a terminal without the markup, keeps their
line breaks (examples stay readable), and appends ``(default: X)`` to every option whose
default means something and whose help does not already say it.
"""

from __future__ import annotations

import argparse
import re

_LITERAL = re.compile(r"``([^`]+)``")
_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def plain(doc: str | None) -> str:
    """``doc`` without reStructuredText literals and roles."""
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1], doc or "")
    return _LITERAL.sub(r"\1", text).replace("\\\\", "\\")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The description as written; ``(default: X)`` where a default is worth saying."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if ("%(default)" in text or "default" in text.lower() or d is None or d is False
                or d == [] or d is argparse.SUPPRESS or action.option_strings == []):
            return text
        return f"{text} (default: %(default)s)"


def parser(prog: str, doc: str | None, first_line: bool = False) -> argparse.ArgumentParser:
    """An ArgumentParser for ``sgoce <prog>`` described by (the first line of) ``doc``."""
    text = plain(doc)
    return argparse.ArgumentParser(prog=prog, formatter_class=HelpFormatter,
                                   description=text.splitlines()[0] if first_line else text)

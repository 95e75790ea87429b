"""``coopsearch --help``: every option says its default, and ``--version``.

An option's help ends with its default (``(default: 10.0)``) unless its text already
says it (``default``), it is required, or it is a flag (off unless given). An option
whose default is left to the scenario says so in its own help text.
"""

from __future__ import annotations

import argparse
from typing import Iterator

_QUIET = (argparse._HelpAction, argparse._VersionAction)


def default_text(action: argparse.Action) -> str | None:
    """What ``--help`` appends to an option's help: ``(default: ...)`` or ``(required)``,
    or None when the help already says it or there is nothing to say."""
    text = action.help or ""
    if text is argparse.SUPPRESS or not action.option_strings or isinstance(action, _QUIET):
        return None
    if "default" in text.lower():
        return None
    if action.required:
        return "(required)"
    d = action.default
    if isinstance(action, argparse._StoreTrueAction):
        return "(default: off)"
    if d is None or d == [] or d is argparse.SUPPRESS:
        return "(default: none)"
    return f"(default: {d})"


class DefaultsFormatter(argparse.HelpFormatter):
    """argparse's formatter with each option's default (:func:`default_text`)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        extra = default_text(action)
        if extra is None:
            return text
        return f"{text} {extra.replace('%', '%%')}" if text else extra.replace("%", "%%")


def parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """``parser`` and every subcommand's parser under it."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):  # aliases share a parser
                yield from parsers(sub)


def show_defaults(parser: argparse.ArgumentParser) -> None:
    """Give ``parser`` and all its subcommands (those added by other packages too) the
    :class:`DefaultsFormatter`."""
    for p in parsers(parser):
        p.formatter_class = DefaultsFormatter


def version() -> str:
    """The installed package's version (its metadata), as ``--version`` prints it."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("coopsearch")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"

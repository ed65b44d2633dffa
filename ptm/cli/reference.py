"""docs/cli.md, generated from the verbs' table: `python -m ptm.cli.reference docs/cli.md` writes it (no path:
prints it), and tests/test_cli_reference.py keeps the file equal to what this writes."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from ptm.cli import VERBS
from ptm.cli.arguments import common_parser
from ptm.cli.verb import HELP_WIDTH, Verb, paragraphs
from ptm.io import write_bytes_atomic

HEADER = """# The `ptm` command

Every pipeline stage is a `ptm` verb; `dvc.yaml` calls the verb a person would type. This page is generated
from the parser (`python -m ptm.cli.reference docs/cli.md`; `tests/test_cli_reference.py` keeps it current),
so `ptm VERB --help` says the same.
"""


def _invocation(action: argparse.Action) -> str:
    """How an argument is written: `--out OUT`, `--json`, `--houses [HOUSES ...]`, `{a,b}`, `spec`."""
    if action.choices is not None:
        value = "{" + ",".join(map(str, action.choices)) + "}"
    else:
        value = str(action.metavar or (action.dest.upper() if action.option_strings else action.dest))
    value = {"*": f"[{value} ...]", "+": f"{value} [{value} ...]", "?": f"[{value}]"}.get(str(action.nargs), value)
    if not action.option_strings:
        return value
    return ", ".join(action.option_strings) + (f" {value}" if action.nargs != 0 else "")


def _cell(text: str) -> str:
    """Text for a markdown table's cell (its bars escaped)."""
    return text.replace("|", "\\|")


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    """A markdown table of the parser's arguments (help left out)."""
    rows = [
        f"| `{_invocation(action)}` | {_cell(action.help or '')} |"
        for action in parser._actions
        if not isinstance(action, argparse._HelpAction)
    ]
    return ["| argument | what it does |", "| --- | --- |", *rows] if rows else []


def _markdown(text: str) -> list[str]:
    """Description text as markdown lines, one per paragraph or list item, paragraphs apart."""
    out: list[str] = []
    for lines in paragraphs(text):
        out += [*lines, ""]
    return out


def _verb_section(verb: Verb) -> list[str]:
    parser = argparse.ArgumentParser(
        prog=f"ptm {verb.name}",
        add_help=False,
        formatter_class=lambda prog: argparse.HelpFormatter(prog, width=HELP_WIDTH),
    )
    verb.arguments(parser)
    usage = textwrap.dedent(" " * len("usage: ") + parser.format_usage().removeprefix("usage: ")).strip()
    return [f"## `ptm {verb.name}`: {verb.summary}", "", *_markdown(verb.description), "```", usage, "```", ""] + (
        [*_arguments_table(parser), ""] if parser._actions else []
    )


def reference() -> str:
    """docs/cli.md's text."""
    lines = [HEADER, "## Options every verb takes", "", *_arguments_table(common_parser()), ""]
    lines += ["Verbs, in the pipeline's order: " + ", ".join(f"`{verb.name}`" for verb in VERBS) + ".", ""]
    for verb in VERBS:
        lines += _verb_section(verb)
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    if len(sys.argv) > 1:
        write_bytes_atomic(Path(sys.argv[1]), reference().encode())
    else:
        print(reference(), end="")

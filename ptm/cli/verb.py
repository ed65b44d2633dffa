"""One verb of the `ptm` command: its name, its help, its arguments and what runs it."""

from __future__ import annotations

import argparse
import json
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ptm.config import Params

HELP_WIDTH = 100  # `ptm VERB --help` wraps the descriptions' paragraphs at this width


@dataclass(frozen=True)
class Verb:
    """A verb: `summary` is its line in `ptm --help`; `description` (markdown paragraphs, blank-line separated)
    says what it does and what it writes, in `ptm VERB --help` and docs/cli.md; `run` returns the pipeline stage
    whose metrics it wrote (None for a verb that is no stage), which `ptm.cli.main` times."""

    name: str
    summary: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Params], str | None]

    def add_to(self, verbs: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
        """Add this verb's parser to `verbs`, with the common options."""
        parser = verbs.add_parser(
            self.name,
            parents=[common],
            help=self.summary,
            description=wrapped(self.description),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        self.arguments(parser)
        parser.set_defaults(run=self.run)


def paragraphs(text: str) -> list[list[str]]:
    """Markdown text as paragraphs, each a list of lines joined up: one line per list item (a paragraph whose first
    line starts with "- "), one line for any other paragraph."""
    out = []
    for block in text.strip().split("\n\n"):
        lines = [line.strip() for line in block.splitlines()]
        if lines[0].startswith("- "):
            items: list[str] = []
            for line in lines:
                if line.startswith("- ") or not items:
                    items.append(line)
                else:
                    items[-1] += " " + line
            out.append(items)
        else:
            out.append([" ".join(lines)])
    return out


def wrapped(text: str) -> str:
    """Markdown paragraphs wrapped for a terminal, list items on lines of their own."""
    return "\n\n".join(
        "\n".join(
            textwrap.fill(line, HELP_WIDTH, subsequent_indent="  " if line.startswith("- ") else "") for line in lines
        )
        for lines in paragraphs(text)
    )


def no_arguments(parser: argparse.ArgumentParser) -> None:
    """A verb with the common options only."""


@dataclass(frozen=True)
class Choice:
    """One entry of a verb's table (a probe, a benchmark): what it measures, and the function that runs it on the
    verb's arguments and returns its result."""

    measures: str
    run: Callable[[argparse.Namespace, Params], dict[str, Any]]


def table_verb(
    name: str,
    summary: str,
    intro: str,
    table: dict[str, Choice],
    arguments: Callable[[argparse.ArgumentParser], None],
) -> Verb:
    """A verb that runs the table's entry its first argument names and prints its result as JSON (`--json`: on
    one line); its description lists the entries."""

    def add_arguments(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("what", choices=list(table), help=f"which {name} to run (listed above)")
        parser.add_argument("--json", action="store_true", help="print one JSON object on one line")
        arguments(parser)

    def run(args: argparse.Namespace, params: Params) -> str | None:
        result = table[args.what].run(args, params)
        print(json.dumps(result, indent=None if args.json else 1, sort_keys=True))
        return None

    listed = "\n".join(f"- `{key}`: {choice.measures}" for key, choice in table.items())
    return Verb(name, summary, f"{intro}\n\n{listed}", add_arguments, run)

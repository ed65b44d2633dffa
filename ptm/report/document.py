"""A report as a list of blocks, written out as Markdown (images beside it) and as one self-contained HTML file."""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ptm.io import write_bytes_atomic

STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4;color:#222}"
    "table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}"
    "td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}th{background:#eee}"
    "td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}"
    ".holds{color:#176117;font-weight:bold}.fails{color:#a31515;font-weight:bold}.unmeasured{color:#777}"
)


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Table:
    frame: pd.DataFrame


@dataclass(frozen=True)
class Image:
    name: str
    png: bytes
    caption: str


Block = Heading | Paragraph | Table | Image


def _markdown_table(frame: pd.DataFrame) -> str:
    cells = frame.astype(object).where(frame.notna(), "")
    lines = [
        "| " + " | ".join(str(column) for column in frame.columns) + " |",
        "| " + " | ".join("---" for _ in frame.columns) + " |",
    ]
    lines += ["| " + " | ".join(str(value).replace("|", "/") for value in row) + " |" for row in cells.to_numpy()]
    return "\n".join(lines)


def write_markdown(blocks: list[Block], path: Path) -> None:
    """`path` (Markdown) with its images in `<stem>-figures/` beside it."""
    figures = path.parent / f"{path.stem}-figures"
    parts = []
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"{'#' * block.level} {block.text}")
        elif isinstance(block, Paragraph):
            parts.append(block.text)
        elif isinstance(block, Table):
            parts.append(_markdown_table(block.frame))
        else:
            write_bytes_atomic(figures / block.name, block.png)
            parts.append(f"![{block.caption}]({figures.name}/{block.name})\n\n*{block.caption}*")
    write_bytes_atomic(path, ("\n\n".join(parts) + "\n").encode())


def _verdict_class(text: str) -> str:
    return {"holds": "holds", "does not hold": "fails", "not measured": "unmeasured"}.get(text, "")


def _html_table(frame: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(column))}</th>" for column in frame.columns)
    rows = []
    for row in frame.astype(object).where(frame.notna(), "").to_numpy():
        cells = []
        for value in row:
            text = html.escape(str(value))
            css = _verdict_class(str(value))
            cells.append(f'<td class="{css}">{text}</td>' if css else f"<td>{text}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def inline_html(text: str) -> str:
    """A paragraph's Markdown inline marks as HTML: `code`, **bold** and [links](url), the rest escaped."""
    escaped = html.escape(text)
    escaped = re.sub(r"`([^`]+)`", r"<code>\1</code>", escaped)
    escaped = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', escaped)
    return re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", escaped)


def write_html(blocks: list[Block], path: Path, title: str) -> None:
    """One HTML file with every image embedded."""
    parts = []
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append(f"<p>{inline_html(block.text)}</p>")
        elif isinstance(block, Table):
            parts.append(_html_table(block.frame))
        else:
            data = base64.b64encode(block.png).decode()
            parts.append(
                f'<figure><img alt="{html.escape(block.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(block.caption)}</figcaption></figure>"
            )
    page = (
        f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{STYLE}</style></head><body>{''.join(parts)}</body></html>\n"
    )
    write_bytes_atomic(path, page.encode())

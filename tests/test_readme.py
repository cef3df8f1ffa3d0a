"""The README renders as written: every command row sits inside a Markdown table (parsed by
markdown-it-py, the CommonMark parser with GitHub's tables), and the commands it lists exist."""

from __future__ import annotations

import pathlib
import re

from markdown_it import MarkdownIt

from team_planner.cli import build_parser

README = (pathlib.Path(__file__).resolve().parent.parent / "README.md").read_text()


def blocks(kind: str) -> list[str]:
    """The inline text of every ``kind`` block (``td``, ``th``, ``paragraph``) of the README."""
    tokens = MarkdownIt("commonmark").enable("table").parse(README)
    return [tokens[i + 1].content for i, t in enumerate(tokens) if t.type == f"{kind}_open"]


def test_every_command_row_renders_inside_a_table():
    """Issue 16: a blank line after the `bench curvature` row left `sim` and eight more rows as raw text."""
    rows = [line for line in README.splitlines() if line.startswith("| `team-planner ")]
    cells = set(blocks("td"))
    assert len(rows) >= 15
    outside = [row[:60] for row in rows if row.split(" | ")[0].removeprefix("| ").replace("\\|", "|") not in cells]
    assert outside == [], "rows rendered as text, not in a table"
    assert not [p for p in blocks("paragraph") if "| `team-planner" in p]


def test_every_command_the_readme_lists_exists():
    commands = build_parser()._subparsers._group_actions[0].choices
    listed = set(re.findall(r"^\| `team-planner ([a-z-]+)", README, flags=re.MULTILINE))
    assert listed and listed <= set(commands), sorted(listed - set(commands))

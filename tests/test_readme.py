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


def subcommand(words: list[str]):
    """The parser of ``team-planner WORDS...`` (``["bench", "team"]``), or None if there is none."""
    parser = build_parser()
    for word in words:
        choices = next((a.choices for a in parser._actions if a.choices and isinstance(a.choices, dict)), {})
        if word not in choices:
            return parser
        parser = choices[word]
    return parser


def test_every_option_a_command_row_lists_exists_on_that_command():
    """Issue 16: the README listed flags `sim` did not take."""
    missing = []
    for row in re.findall(r"^\| `team-planner ([^`]+)`", README, flags=re.MULTILINE):
        words = re.findall(r"^(?:[a-z][a-z-]*\s?)+", row)[0].split()
        options = {o for a in subcommand(words)._actions for o in a.option_strings}
        missing += [
            f"{' '.join(words)} {flag}" for flag in re.findall(r"--[a-z][a-z0-9-]*", row) if flag not in options
        ]
    assert missing == []


def test_the_options_every_process_takes_exist_on_every_process():
    sentence = re.search(r"Every process command \((.+?)\) takes (.+?) \(a config", README, flags=re.DOTALL)
    assert sentence, "the README names the options every process takes"
    commands = re.findall(r"`([a-z-]+)`", sentence[1])
    flags = set(re.findall(r"--[a-z][a-z-]*", sentence[2]))
    assert len(commands) >= 5 and len(flags) >= 6
    missing = [
        f"{c} {f}"
        for c in commands
        for f in flags
        if f not in {o for a in subcommand([c])._actions for o in a.option_strings}
    ]
    assert missing == []

"""The README and the docs render as written and say what the code does: the README stays short and
starts with the two commands CI runs, docs/commands.md documents every option of every command
(read from the argparse parsers) in Markdown tables that render as tables (markdown-it-py, the
CommonMark parser with GitHub's tables), and every relative link resolves, #anchors included."""

from __future__ import annotations

import argparse
import pathlib
import re
import unicodedata
from urllib.parse import unquote

import pytest
from markdown_it import MarkdownIt

from team_planner.cli import build_parser

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
COMMANDS = (ROOT / "docs" / "commands.md").read_text()
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MAX_README_LINES = 250
MAIN_JOB = "python3 -m pip install -e . && team-planner sim"
TEST_JOB = "python3 -m pip install -e '.[test]' && team-planner warm-up && python3 -m pytest"


def tokens(text: str):
    return MarkdownIt("commonmark").enable("table").parse(text)


def blocks(text: str, kind: str) -> list[str]:
    """The inline text of every ``kind`` block (``td``, ``th``, ``paragraph``) of ``text``."""
    parsed = tokens(text)
    return [parsed[i + 1].content for i, t in enumerate(parsed) if t.type == f"{kind}_open"]


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every ``team-planner`` command's parser by its words (``"sim"``, ``"bench planner"``)."""

    def walk(parser, words):
        subs = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        if subs is None:
            yield " ".join(words), parser
            return
        for name, sub in subs.choices.items():
            yield from walk(sub, [*words, name])

    return dict(walk(build_parser(), []))


def sections(text: str) -> dict[str, str]:
    """docs/commands.md's sections by their command words: the text under ``## `team-planner WORDS```."""
    parts = re.split(r"^## `team-planner ([a-z -]+)`$", text, flags=re.MULTILINE)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: lower case, punctuation dropped (but ``-`` and ``_``),
    each space a hyphen."""
    text = unicodedata.normalize("NFC", heading.strip().lower())
    text = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LMN")
    return text.replace(" ", "-")


def anchors(path: pathlib.Path) -> set[str]:
    """Every heading anchor of a Markdown page, numbered as GitHub numbers repeated ones."""
    parsed = tokens(path.read_text())
    seen: dict[str, int] = {}
    for i, t in enumerate(parsed):
        if t.type == "heading_open":
            inline = parsed[i + 1]
            text = "".join(c.content for c in inline.children if c.type in ("text", "code_inline"))
            base = slug(text)
            seen[base] = seen.get(base, -1) + 1
            yield base if seen[base] == 0 else f"{base}-{seen[base]}"


def links(path: pathlib.Path) -> list[str]:
    """Every link and image target of a page, as markdown-it resolves them (code blocks left out)."""

    def walk(children):
        for c in children or []:
            if c.type == "link_open":
                yield c.attrs["href"]
            elif c.type == "image":
                yield c.attrs["src"]
            yield from walk(c.children)

    return [href for t in tokens(path.read_text()) if t.type == "inline" for href in walk(t.children)]


def test_the_readme_is_short():
    """Issue 30: 1,562 lines was a manual, not a start; the reference lives in docs/."""
    assert len(README.splitlines()) <= MAX_README_LINES


def test_the_readme_starts_with_the_main_job_and_the_test_command_ci_runs():
    first_code = next(t.content for t in tokens(README) if t.type == "fence")
    assert MAIN_JOB in first_code.splitlines()
    assert TEST_JOB in first_code.splitlines()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install" in ci and "'.[test]'" in ci and "warm-up" in ci and "pytest" in ci


def test_every_command_is_in_the_table_of_commands_and_has_a_section():
    """Each command once in the table (one-line cells that render as cells) and once as a section."""
    cells = set(blocks(COMMANDS, "td"))
    listed = set(re.findall(r"^\| \[`team-planner ([a-z -]+)`\]", COMMANDS, flags=re.MULTILINE))
    assert listed == set(commands())
    assert all(f"[`team-planner {words}`](#{slug('team-planner ' + words)})" in cells for words in listed)
    assert set(sections(COMMANDS)) == set(commands())
    assert not [p for p in blocks(COMMANDS, "paragraph") if "| [`team-planner" in p], "rows rendered as text"


@pytest.mark.parametrize("words", sorted(commands()))
def test_every_option_of_every_command_is_documented_in_its_section(words):
    """Every option the command's parser takes, ``--help`` aside, is named in its docs/commands.md
    section; every option the section names is one the command takes (issue 16: flags `sim` did not take)."""
    section = sections(COMMANDS)[words]
    parser = commands()[words]
    options = {o for a in parser._actions if not isinstance(a, argparse._HelpAction) for o in a.option_strings}
    synopsis, _, option_list = section.partition("\nOptions:\n")
    listed = {o for item in re.findall(r"^- `([^`]+)`", option_list, flags=re.MULTILINE) for o in item.split(" ")[0::1]}
    listed = {o.rstrip(",") for o in listed if o.startswith("-")}
    assert sorted(options - listed) == [], "options missing from the section"
    assert sorted(listed - options) == [], "options the command does not take"
    code = re.findall(r"```\n(.*?)```", synopsis, flags=re.DOTALL)
    assert code, "a synopsis"
    assert sorted(set(re.findall(r"--[a-z][a-z0-9-]*", code[0])) - options) == []


def test_the_options_every_process_takes_exist_on_every_process():
    sentence = re.search(r"Every process command \((.+?)\) takes (.+?) \(a config", COMMANDS, flags=re.DOTALL)
    assert sentence, "docs/commands.md names the options every process takes"
    names = re.findall(r"`([a-z-]+)`", sentence[1])
    flags = set(re.findall(r"--[a-z][a-z-]*", sentence[2]))
    assert len(names) >= 5 and len(flags) >= 6
    every = commands()
    missing = [
        f"{c} {f}" for c in names for f in flags if f not in {o for a in every[c]._actions for o in a.option_strings}
    ]
    assert missing == []


def test_every_command_the_readme_shows_exists():
    every = commands()
    shown = re.findall(r"^team-planner ([a-z][a-z -]*?)(?= --| [A-Za-z./]*\.|$| +#)", README, flags=re.MULTILINE)
    assert shown
    assert sorted({w.strip() for w in shown} - set(every) - {w.split()[0] for w in every}) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    """Files and #anchors, as GitHub resolves them from the page's own folder."""
    broken = []
    for href in links(page):
        if re.match(r"[a-z]+:", href):
            continue
        target, _, anchor = unquote(href).partition("#")
        path = (page.parent / target).resolve() if target else page
        if not path.exists() or (anchor and (path.suffix != ".md" or anchor not in set(anchors(path)))):
            broken.append(href)
    assert broken == [], broken


def test_the_link_checker_sees_links_and_anchors():
    """The checker itself: GitHub's slugs (dashes, underscores and code spans kept), repeated headings."""
    assert slug("Fouls and what the team achieves — `team-planner bench fouls`") == (
        "fouls-and-what-the-team-achieves--team-planner-bench-fouls"
    )
    assert (
        slug("Your own strategy: goals and `team_planner.client`") == "your-own-strategy-goals-and-team_plannerclient"
    )
    assert "what-team-planner-sim-prints" in set(anchors(ROOT / "docs" / "team.md"))
    assert "docs/commands.md" in links(ROOT / "README.md")


def python_imports() -> list[tuple[str, str]]:
    """(page, line) for every project import in the pages' ``python`` code blocks."""
    found = []
    for page in PAGES:
        for token in tokens(page.read_text()):
            if token.type == "fence" and token.info.strip() == "python":
                found += [(page.name, line.strip()) for line in token.content.splitlines()
                          if re.match(r"\s*(from|import) team_planner\b", line)]  # fmt: skip
    return found


def test_the_pages_python_examples_import_what_exists():
    imports = python_imports()
    assert any(page == "README.md" for page, _ in imports), "the README's strategy example imports the client"
    for page, line in imports:
        try:
            exec(line, {})
        except ImportError as exc:
            pytest.fail(f"{page}: `{line}` no longer imports: {exc}")

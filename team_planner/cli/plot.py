"""``team-planner plot``: PNG figures drawn from the project's own code (:mod:`team_planner.cli.figures`).

``team-planner plot SCENARIO.json [...] --out PATH.png`` draws scenarios with each mode's path;
``team-planner plot --figure NAME --out PATH.png`` one of the docs' figures, and ``--figure all
--out DIR`` every one of them under its file name in ``DIR`` (the docs' are ``docs/figures``).
matplotlib is the optional extra ``plot``, imported only when this command runs.
"""

from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

from team_planner.cli.plan import MAX_FILE_BYTES, decode_json
from team_planner.planning.scenario import MODES, ScenarioError, parse_scenario
from team_planner.transport.options import number

FIGURE_NAMES = ("examples", "streamlines", "robust", "field", "curvature")  # figures.FIGURES, without matplotlib
EXAMPLES_DIR = Path(__file__).resolve().parents[2] / "examples"  # the source tree's paper-figure scenarios
MISSING = "team-planner plot needs matplotlib: pip install 'team-planner[plot]'"


def add_parser(commands) -> None:
    p = commands.add_parser("plot", help="draw scenarios' paths or the docs' figures as PNG files (needs matplotlib)")
    p.add_argument("scenarios", nargs="*", type=Path, metavar="SCENARIO",
                   help="scenario .json (or .jsonl, one per line) to draw with its paths, one panel each")  # fmt: skip
    p.add_argument("--figure", choices=(*FIGURE_NAMES, "all"),
                   help="a docs figure instead of scenarios: examples (the paper-figure examples' paths), "
                   "streamlines (the flows), robust (the robust mode's shapes), field (the SSL field's frame), "
                   "curvature (bench curvature's tables); all: every one into the directory --out")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, metavar="PATH",
                   help="PNG file to write (overwritten); a directory for --figure all")  # fmt: skip
    p.add_argument("--mode", choices=(*MODES, "both"), default="both",
                   help="scenarios: the path(s) to draw (default both: the paper's and the robust mode's)")  # fmt: skip
    p.add_argument("--examples", type=Path, default=EXAMPLES_DIR, metavar="DIR",
                   help="where --figure examples finds fig*.json (default: the source tree's examples/)")  # fmt: skip
    p.add_argument("--division", choices=("A", "B"), default="A",
                   help="--figure field: the SSL division (default A, the world model's default field)")  # fmt: skip
    p.add_argument("--grid", type=number(20, 1000, integer=True), default=240, metavar="N",
                   help="--figure streamlines: velocity grid points per axis, 20..1000 (default 240)")  # fmt: skip
    p.add_argument("--dpi", type=number(30, 300, integer=True), default=100,
                   help="resolution, 30..300 dots per inch (default 100)")  # fmt: skip
    p.set_defaults(run=main)


def main(args) -> int:
    if bool(args.scenarios) == bool(args.figure):
        return _fail("give scenario files or --figure NAME, not both and not neither")
    figures = _figures()
    if figures is None:
        return _fail(MISSING, prefix=False)
    started = time.perf_counter()
    try:
        written = _draw(figures, args)
    except (ScenarioError, ValueError) as err:
        return _fail(str(err))
    except OSError as err:
        return _fail(f"cannot read or write {err.filename}: {err.strerror}")
    for path in written:
        print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")
    print(f"{len(written)} figure(s) in {time.perf_counter() - started:.1f} s")
    return 0


def _figures():
    """The drawing module with the Agg backend chosen, or None without matplotlib."""
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")  # files only: never a display, whatever MPLBACKEND says
    from team_planner.cli import figures

    return figures


def _draw(figures, args) -> list[Path]:
    modes = MODES if args.mode == "both" else (args.mode,)
    if args.scenarios:
        scenarios = [s for path in args.scenarios for s in load(path)]
        return [figures.save(figures.scenario_figure(scenarios, modes), args.out, args.dpi)]
    names = FIGURE_NAMES if args.figure == "all" else (args.figure,)
    written = []
    for name in names:
        path = args.out / figures.FILE_NAMES[name] if args.figure == "all" else args.out
        scenarios = examples(args.examples) if name == "examples" else None
        fig = figures.build(name, scenarios, points=args.grid, division=args.division)
        written.append(figures.save(fig, path, args.dpi))
    return written


def load(path: Path) -> list:
    """The scenarios of a .json (one) or .jsonl (one per non-blank line) file; ScenarioError names
    the file (and line) of a bad one, OSError a file that cannot be read."""
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f"{path} is {size} bytes, over the {MAX_FILE_BYTES} a scenario file may have")
    data = path.read_bytes()
    if path.suffix != ".jsonl":
        return [_parse(data, f"{path}", "the file")]
    lines = enumerate(data.splitlines(), start=1)
    return [_parse(line, f"{path}:{number}", f"line {number}") for number, line in lines if line.strip()]


def _parse(data: bytes, where: str, what: str):
    try:
        return parse_scenario(decode_json(data, what))
    except ScenarioError as err:
        raise ScenarioError(f"{where}: {err}") from None


def examples(directory: Path) -> list:
    """The paper-figure examples ``fig*.json`` of ``directory``, in the paper's order (fig3a ... fig12)."""
    paths = sorted(directory.glob("fig*.json"), key=_figure_order)
    if not paths:
        raise ScenarioError(f"no fig*.json examples in {directory} (give the directory with --examples DIR)")
    return [s for path in paths for s in load(path)]


def _figure_order(path: Path):
    """``fig11_x`` after ``fig9_y``: the figure's number, then the name."""
    number = re.match(r"fig(\d+)", path.name)
    return (int(number.group(1)) if number else math.inf, path.name)


def _fail(message: str, prefix: bool = True) -> int:
    print(f"team-planner plot: {message}" if prefix else message, file=sys.stderr)
    return 2

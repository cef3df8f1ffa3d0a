"""``team-planner plot``: real PNGs from a scenario and from the streamline figure, one-line errors
with exit code 2 for bad input, and matplotlib imported only when the command runs."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from team_planner.cli import main, plot

pytest.importorskip("matplotlib")  # the `plot` extra (in the `test` extra too)

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"
FAST = EXAMPLES / "fig11_goal_square_unconstrained.json"  # both modes in a few hundred steps
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def drawn(path: pathlib.Path) -> np.ndarray:
    """The PNG's pixels, (H, W, channels) in [0, 1], after checking it is a PNG that shows something."""
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG_SIGNATURE
    pixels = imread(path)
    assert pixels.ndim == 3 and min(pixels.shape[:2]) >= 200
    assert pixels[..., :3].std() > 0.05, "a blank image"
    return pixels


def test_a_scenario_is_drawn_with_both_modes_paths(tmp_path, capsys):
    out = tmp_path / "scenario.png"
    assert main(["plot", str(FAST), "--out", str(out), "--dpi", "60"]) == 0
    drawn(out)
    assert f"wrote {out}" in capsys.readouterr().out


def test_the_streamline_figure_is_drawn_on_a_small_grid(tmp_path):
    out = tmp_path / "streamlines.png"
    assert main(["plot", "--figure", "streamlines", "--grid", "40", "--dpi", "50", "--out", str(out)]) == 0
    drawn(out)


def test_the_field_figure_is_drawn_for_either_division(tmp_path):
    for division in ("A", "B"):
        out = tmp_path / f"field_{division}.png"
        assert main(["plot", "--figure", "field", "--division", division, "--dpi", "50", "--out", str(out)]) == 0
        drawn(out)


def test_the_streamlines_are_the_planners_own_flow():
    """The figure's grid is planner.flow_velocity with obstacles masked, not a copy of the maths."""
    from team_planner.cli.figures import streamlines
    from team_planner.planning.planner import FlowParams, flow_velocity

    panel = streamlines.flow_panels()[3]  # the ellipse
    params = FlowParams(Qs_over_Qe=0.0, V_mps=None)
    x, y, velocity = streamlines.flow_on_grid(panel, params, 21)
    assert velocity.shape == (21, 21) and np.isnan(velocity[10, 10])  # the grid's centre is inside the ellipse
    z = np.array([x[2] + 1j * y[3]])
    expected, _ = flow_velocity(z, np.zeros(1), np.array([panel.target]), panel.obstacles, params)
    assert velocity[3, 2] == pytest.approx(expected[0])


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (None, "cannot read or write"),
        (b'{"name": "x", "start": ', "is not valid JSON"),
        (b'{"name": "x", "start": {"x": 0, "y": 0}}', "missing required key 'targets'"),
    ],
    ids=["missing file", "malformed JSON", "not a scenario"],
)
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys, content, words):
    scenario = tmp_path / "bad.json"
    if content is not None:
        scenario.write_bytes(content)
    out = tmp_path / "never.png"
    assert main(["plot", str(scenario), "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("team-planner plot: ") and words in lines[0], lines
    assert str(scenario) in lines[0] and not out.exists()


def test_a_bad_line_of_a_jsonl_is_named_by_its_number(tmp_path, capsys):
    batch = tmp_path / "two.jsonl"
    batch.write_text(json.dumps(json.loads(FAST.read_text())) + "\n[1, 2]\n")
    assert main(["plot", str(batch), "--out", str(tmp_path / "never.png")]) == 2
    assert f"{batch}:2: " in capsys.readouterr().err


@pytest.mark.parametrize("argv", [[], [str(FAST), "--figure", "field"]], ids=["neither", "both"])
def test_scenarios_or_a_figure_but_not_both(tmp_path, capsys, argv):
    assert main(["plot", *argv, "--out", str(tmp_path / "x.png")]) == 2
    assert "give scenario files or --figure NAME" in capsys.readouterr().err


def test_without_matplotlib_the_command_says_how_to_get_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` now raises ImportError
    assert main(["plot", "--figure", "field", "--out", str(tmp_path / "x.png")]) == 2
    assert capsys.readouterr().err.strip() == "team-planner plot needs matplotlib: pip install 'team-planner[plot]'"


def test_the_command_table_does_not_import_matplotlib():
    code = "import sys; from team_planner.cli import build_parser; build_parser(); print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def test_the_figure_names_match_the_drawing_module():
    from team_planner.cli import figures

    assert plot.FIGURE_NAMES == figures.FIGURES and set(figures.FILE_NAMES) == set(figures.FIGURES)

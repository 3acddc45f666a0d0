"""Example scenes: ``ablate eval run=DIR scenes=N`` plans them as the evaluation does and writes
``scenes.json``; ``ablate report`` draws that file without loading a model (a real tiny Linear
run, and a PointMaze scene executed in the simulator, its executed path drawn)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import envs
from ablate.cli import main
from ablate.data.shards import write_json
from ablate.evaluate import EvalSpec
from ablate.methods import Method, Plans
from ablate.scenes import plan_scenes
from ablate.stl import parse, robustness
from reports import figures
from reports.scenes import find_scenes, read_scenes

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]
REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = ("ablate.fit", "ablate.planner", "ablate.methods", "ablate.scenes", "encoders", "backbones")


@pytest.fixture(scope="module")
def tiny_run(tiny_data, tmp_path_factory):
    """A 1-epoch Linear run under ``<root>/runs/tiny``, evaluated on 1 val spec: (root, run)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny models run several times faster on one thread of a busy machine
    root = tmp_path_factory.mktemp("home") / "runs"
    folder = root / "tiny"
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={folder}", "trainer.max_epochs=1",
                 "logger.wandb=disabled", "eval.n_specs=1", "eval.samples=4", "eval.ode_steps=2",
                 "eval.splits=[val]", "trainer.batch_size=8", *SMALL]) == 0
    yield root, folder
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def scenes_file(tiny_run):
    root, folder = tiny_run
    before = sorted(p.name for p in folder.iterdir())
    assert main(["eval", f"run={folder}", "scenes=2"]) == 0
    assert sorted(p.name for p in folder.iterdir()) == sorted([*before, "scenes.json"])  # no results file
    return folder / "scenes.json"


def test_eval_scenes_writes_planned_states_robustness_and_flags(scenes_file, tiny_run, tiny_data) -> None:
    _, folder = tiny_run
    data = json.loads(scenes_file.read_text())
    assert data["env"] == "linear" and data["run"] == str(folder.resolve()) and data["seed"] == 0
    assert data["planned_states"] == "rollout" and data["overrides"] == []
    assert data["eval"]["splits"] == ["val"] and data["eval"]["samples"] == 4 and data["eval"]["ode_steps"] == 2
    assert 1 <= len(data["scenes"]) <= 2
    env = envs.make("linear")
    for s in data["scenes"]:
        assert s["split"] == "val" and s["template"] in ("single", "multi", "sequential", "partial")
        assert len(s["x0"]) == env.state_dim
        planned = torch.tensor(s["planned"], dtype=torch.float64)
        assert planned.shape == (min(4, data["eval"]["samples"]), env.horizon + 1, env.state_dim)
        assert torch.allclose(planned[:, 0], torch.tensor(s["x0"], dtype=torch.float64)[None], atol=1e-5)
        rho = robustness(parse(s["formula"]), env.positions(planned))
        assert rho.tolist() == pytest.approx(s["planned_rho"], abs=1e-4)  # exact robustness of each
        assert s["planned_rho"] == sorted(s["planned_rho"], reverse=True)  # best first
        assert s["planned_satisfied"] == [r > 0 for r in s["planned_rho"]]
        assert s["best_rho"] == s["planned_rho"][0] and s["satisfied"] == (s["best_rho"] > 0)
        assert s["executed"] is None and s["executed_rho"] is None and s["executed_satisfied"] is None
    # best of K as the evaluation does: the same seed, the same first val spec, the same score
    with open(folder / "eval.csv") as f:
        (row,) = list(csv.DictReader(f))
    first = data["scenes"][0]
    assert int(row["spec"]) == first["spec"] and float(row["best_rho"]) == pytest.approx(first["best_rho"], abs=1e-5)


def test_eval_scenes_with_overrides_is_tagged_and_bad_counts_are_one_line_errors(tiny_run, capsys) -> None:
    _, folder = tiny_run
    assert main(["eval", f"run={folder}", "scenes=1", "samples=2"]) == 0
    assert f"scenes: {folder / 'scenes-samples2.json'}" in capsys.readouterr().out
    data = json.loads((folder / "scenes-samples2.json").read_text())
    assert len(data["scenes"]) == 1 and len(data["scenes"][0]["planned"]) == 2 and data["overrides"] == ["samples=2"]
    for bad, says in (("scenes=0", "scenes must be a whole number >= 1"), ("scenes=abc", "got 'abc'"),
                      ("scenes=2 samples=0", "eval.samples"), ("scenes=2 sample=3", "did you mean 'samples'")):
        assert main(["eval", f"run={folder}", *bad.split()]) == 2
        assert says in capsys.readouterr().err, bad
    assert main(["eval", "method=grad", "env=linear", "scenes=2"]) == 2
    assert "ablate eval run=DIR scenes=8" in capsys.readouterr().err


@pytest.mark.heavy(10)
def test_report_draws_the_scenes_file_without_loading_a_model(scenes_file, tiny_run, tmp_path, monkeypatch) -> None:
    root, folder = tiny_run
    assert find_scenes(root) == sorted(folder.glob("scenes*.json"))

    def no_model(*args, **kwargs):
        raise AssertionError("the report loaded a checkpoint")

    monkeypatch.setattr(torch, "load", no_model)
    drawn = figures.scenes(root, tmp_path, choice=scenes_file)
    assert drawn.paths is not None, drawn.reason
    assert [p.suffix for p in drawn.paths] == [".pdf", ".png"] and all(p.stat().st_size > 1000 for p in drawn.paths)
    data = json.loads(scenes_file.read_text())
    assert [r["spec"] for r in drawn.records] == [s["spec"] for s in data["scenes"]]
    assert all(r["run"] == str(folder.resolve()) and not r["executed"] for r in drawn.records)
    # a whole report in a fresh interpreter: every figure module imported, no model code among them
    code = ("import sys; from reports.build import build; b = build(sys.argv[1], sys.argv[2]); "
            "d = [x for x in b.figures if x.name == 'scenes'][0]; assert d.paths, d.reason; "
            f"bad = [m for m in sys.modules if m.startswith({FORBIDDEN!r})]; assert not bad, bad")
    done = subprocess.run([sys.executable, "-c", code, str(root), str(tmp_path / "report")], cwd=REPO,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "scenes.png" in (tmp_path / "report" / "report.md").read_text()


def test_no_scenes_file_says_how_to_make_one_and_a_bad_one_says_why(tmp_path, capsys) -> None:
    (tmp_path / "runs" / "r").mkdir(parents=True)
    drawn = figures.scenes(tmp_path / "runs", tmp_path / "out")
    assert drawn.paths is None and "run `ablate eval run=DIR scenes=8`" in drawn.reason
    bad = tmp_path / "runs" / "r" / "scenes.json"
    for text, says in (("{not json", "not a readable JSON file"), ('{"env": "linear", "scenes": []}', "non-empty list"),
                       ('{"env": "nowhere", "scenes": [{}]}', "has no spec"),
                       (json.dumps({"env": "linear", "scenes": [{"spec": 0, "template": "single", "formula": "F[0,5]",
                                                               "x0": [0, 0], "planned": [[0, 0]], "planned_rho": [0],
                                                               "best_rho": 0}]}), "planned must be a non-empty 3-D")):
        bad.write_text(text)
        drawn = figures.scenes(tmp_path / "runs", tmp_path / "out")
        assert drawn.paths is None and drawn.reason.startswith(f"could not draw {bad}") and says in drawn.reason, text
    bad.write_text(json.dumps({"env": "nowhere", "scenes": [{"spec": 0, "template": "single", "formula": "F[0,5] "
                               "circle(0, 0, 1)", "x0": [0, 0], "planned": [[[0, 0]]], "planned_rho": [0],
                               "best_rho": 0}]}))
    assert "unknown env 'nowhere'" in figures.scenes(tmp_path / "runs", tmp_path / "out").reason
    assert read_scenes(bad).scenes[0].satisfied is False


class TourMethod(Method):
    """Stand-in plans for a maze: the first follows ``path`` (predicted states), the others
    stay at the start; the controls are zero (the simulator's controller tracks the states)."""

    name = "tour"

    def __init__(self, path: torch.Tensor, samples: int = 3) -> None:
        self.path, self.samples = path, samples

    def plan(self, formula, x0, generator, also_keep=None) -> Plans:
        still = x0[None].expand(len(self.path), -1)
        predicted = torch.stack([self.path, *[still] * (self.samples - 1)])
        return Plans(torch.zeros(self.samples, len(self.path) - 1, 2), predicted)


def test_a_maze_scene_is_executed_and_its_executed_path_drawn(tmp_path, monkeypatch) -> None:
    from envs.maze import MazeGrid, corner_waypoints

    env, grid = envs.make("pointmaze"), MazeGrid()
    start, goal = (1, 1), (1, 4)
    waypoints = np.array([grid.cell_to_xy(c) for c in [start, *corner_waypoints(grid.astar(start, goal), keep=[goal])]])
    t = np.linspace(0, 1, env.horizon + 1)
    along = np.stack([np.interp(t, np.linspace(0, 1, len(waypoints)), waypoints[:, k]) for k in range(2)], -1)
    path = torch.tensor(np.concatenate([along, np.zeros_like(along)], -1), dtype=torch.float32)
    gx, gy = grid.cell_to_xy(goal)
    item = EvalSpec(7, f"F[0,{env.horizon - 1}] box({gx}, {gy}, 1)", 0, "val", path[0].numpy())
    (scene,) = plan_scenes(TourMethod(path), env, [item])
    assert len(scene["planned"]) == 3 and scene["planned_rho"][0] > 0 > scene["planned_rho"][1]
    executed = torch.tensor(scene["executed"], dtype=torch.float64)
    assert executed.shape == (env.horizon + 1, 4) and (executed[:, :2] - path[:, :2]).abs().max() < 0.3
    rho = robustness(parse(scene["formula"]), env.positions(executed[None])).item()
    assert scene["executed_rho"] == pytest.approx(rho, abs=1e-4) and scene["best_rho"] == scene["executed_rho"]
    assert scene["satisfied"] and scene["executed_satisfied"]
    folder = tmp_path / "runs" / "maze-run"
    folder.mkdir(parents=True)
    write_json(folder / "scenes.json", {"run": str(folder), "env": "pointmaze", "planned_states": "predicted",
                                        "scenes": [scene]})
    saved = {}

    def keep(fig, out, name):
        saved["fig"] = fig
        return [Path(out) / f"{name}.pdf", Path(out) / f"{name}.png"]

    from reports import io

    def keep_with_dpi(fig, out, name, dpi=110):
        return keep(fig, out, name)

    monkeypatch.setattr(io, "save_figure", keep_with_dpi)  # every figure module saves through reports.io
    drawn = figures.scenes(tmp_path / "runs", tmp_path / "out")
    assert drawn.paths is not None, drawn.reason
    assert drawn.records[0]["executed"] and "executed rho" in saved["fig"].axes[0].get_title()
    dashed = [line for line in saved["fig"].axes[0].get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 1 and np.allclose(dashed[0].get_xydata(), executed[:, :2].numpy(), atol=1e-5)

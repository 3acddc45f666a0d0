"""The ``ablate`` command line: stl show / rho / sample, errors, and the planned jobs."""

from __future__ import annotations

import numpy as np
import pytest

from ablate.cli import main

EXAMPLE = "F[0,20] circle(1, 2, 0.5) & G[0,63] !box(0, 0, 1) & (!circle(3, 3, 1)) U[0,63] circle(-2, 1, 0.6)"


def test_show_prints_tree_and_facts(capsys) -> None:
    assert main(["stl", "show", EXAMPLE]) == 0
    out = capsys.readouterr().out
    assert "nodes: 10" in out and "horizon needed: 64 steps" in out
    assert "objects (4): circle(1, 2, 0.5), box(0, 0, 1), circle(3, 3, 1), circle(-2, 1, 0.6)" in out
    assert "\n      !\n        box(0, 0, 1)\n" in out  # the outline nests G[0,63] > ! > box


def test_show_reports_syntax_errors_with_a_caret(capsys) -> None:
    assert main(["stl", "show", "F[0,20] circle(1, 2 0.5)"]) == 2
    err = capsys.readouterr().err
    assert "expected ',' or ')'" in err and "column 21" in err
    assert err.splitlines()[-1] == "  " + " " * 20 + "^"
    assert "Traceback" not in err


def test_rho_scores_npy_trajectories(tmp_path, capsys) -> None:
    traj = np.zeros((2, 5, 2))
    traj[0, 3] = (1.0, 2.0)  # inside circle(1, 2, 0.5) at t = 3
    path = tmp_path / "traj.npy"
    np.save(path, traj)
    assert main(["stl", "rho", "F[0,4] circle(1, 2, 0.5)", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines.pop(0) == "trajectory\trho\tverdict"
    assert lines[0] == "0\t0.5\tsatisfied"
    # trajectory 1 stays at the origin: 0.5 - sqrt(5)
    assert lines[1] == f"1\t{0.5 - 5 ** 0.5:.6g}\tviolated"
    assert lines[2] == "satisfied: 1/2"


def test_rho_warns_when_the_trace_is_shorter_than_the_formula(tmp_path, capsys) -> None:
    path = tmp_path / "one.npy"
    np.save(path, np.zeros((3, 2)))
    assert main(["stl", "rho", "G[0,9] circle(0, 0, 1)", str(path)]) == 0
    out = capsys.readouterr().out
    assert "trace has 3 steps, the formula looks 10 ahead" in out and "0\t1\tsatisfied" in out


def test_rho_rejects_missing_and_pickled_files(tmp_path, capsys) -> None:
    assert main(["stl", "rho", "true", str(tmp_path / "none.npy")]) == 2
    assert "none.npy: no such file" in capsys.readouterr().err
    pickled = tmp_path / "obj.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    assert main(["stl", "rho", "true", str(pickled)]) == 2
    assert "obj.npy: not a plain .npy array" in capsys.readouterr().err
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros(4))
    assert main(["stl", "rho", "true", str(flat)]) == 2
    assert "expected a numeric array (L, d) or (B, L, d), got (4,)" in capsys.readouterr().err


def test_sample_is_reproducible(capsys) -> None:
    main(["stl", "sample", "-n", "4", "--seed", "5"])
    first = capsys.readouterr().out
    main(["stl", "sample", "-n", "4", "--seed", "5"])
    assert capsys.readouterr().out == first
    assert [line.split("]")[0] for line in first.splitlines()[::2]] == [
        "[single", "[multi", "[sequential", "[partial"]


def test_every_job_of_the_study_is_a_subcommand(capsys) -> None:
    for command in ("stl", "data", "config", "fit", "eval", "plan", "compare", "sweep", "runs", "report"):
        with pytest.raises(SystemExit) as exit_info:
            main([command, "--help"])
        assert exit_info.value.code == 0 and f"ablate {command}" in capsys.readouterr().out


def test_rho_nodes_scores_every_subformula_at_t0(tmp_path, capsys) -> None:
    """F[0,4] circle(1,2,0.5) & !box(0,0,1), by hand: trajectory 0 starts at the origin (inside
    the box: margin 1/2 - 0) and visits (1, 2) at t = 3; trajectory 1 stays at (3, 0)."""
    traj = np.zeros((2, 5, 2))
    traj[0, 3] = (1.0, 2.0)
    traj[1, :] = (3.0, 0.0)
    path = tmp_path / "traj.npy"
    np.save(path, traj)
    assert main(["stl", "rho", "F[0,4] circle(1, 2, 0.5) & !box(0, 0, 1)", str(path), "--nodes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    start = lines[0].index("traj 0")
    assert lines[0][:start].strip() == "node (robustness at t = 0)" and lines[0][start:].split() == ["traj", "0", "traj", "1"]
    rows = {line[:start].strip(): line[start:].split() for line in lines[2:7]}
    far = 0.5 - 8 ** 0.5  # trajectory 1 to the circle, at every step
    assert rows == {"&": ["-0.5", f"{far:.4g}"], "F[0,4]": ["0.5", f"{far:.4g}"],
                    "circle(1, 2, 0.5)": [f"{0.5 - 5 ** 0.5:.4g}", f"{far:.4g}"],  # at t = 0, not where F looks
                    "!": ["-0.5", "2.5"], "box(0, 0, 1)": ["0.5", "-2.5"]}
    assert lines[8] == "trajectory\trho\tverdict" and lines[9] == "0\t-0.5\tviolated"

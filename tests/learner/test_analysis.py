"""Analysis tests: pure metrics, result files, bag reading, CLI errors (no ROS needed)."""

import subprocess
import sys

import numpy as np
import pytest
from bagutil import write_bag, write_string_bag
from haql_learner.cli.analysis import analyze_path
from haql_learner.cli.analysis import main as analyze_main
from haql_learner.core.bag import load_bag
from haql_learner.cli.driver import main as robot_main
from haql_learner.core.metrics import episode_lengths_from_steps, steps_matrix, table_iii
from haql_learner.core.results import load_results
from scipy import stats


def test_steps_matrix_drops_incomplete_sessions():
    rows = [
        {"algorithm": "q", "session": s, "episode": e, "steps": 10 * s + e}
        for s in range(3)
        for e in range(1, 4)
        if not (s == 1 and e == 3)
    ]
    ids, m = steps_matrix(rows, "q")
    assert ids == [0, 2] and m.tolist() == [[1, 2, 3], [21, 22, 23]]
    assert steps_matrix(rows, "haql")[1].size == 0


def test_table_iii_matches_scipy_student_t():
    rng = np.random.default_rng(0)
    q = rng.integers(1000, 20000, size=(30, 10)).astype(float)
    h = rng.integers(20, 200, size=(30, 10)).astype(float)
    rows = table_iii(q, h)
    assert [r.episode for r in rows] == [5, 6, 7, 8, 9]
    ref = stats.ttest_ind(q[:, 4], h[:, 4], equal_var=True)
    assert rows[0].abs_t == pytest.approx(abs(ref.statistic)) and rows[0].p_value == pytest.approx(ref.pvalue)
    assert rows[0].q_std == pytest.approx(q[:, 4].std(ddof=1)) and rows[0].haql_mean == pytest.approx(h[:, 4].mean())


def test_episode_lengths_from_steps():
    steps = [("q", 0, 1, i) for i in range(1, 8)] + [("q", 0, 2, i) for i in range(1, 4)]
    assert episode_lengths_from_steps(steps) == [
        {"algorithm": "q", "session": 0, "episode": 1, "steps": 7},
        {"algorithm": "q", "session": 0, "episode": 2, "steps": 3},
    ]


def test_driver_results_and_report(tmp_path, capsys):
    out = tmp_path / "res"
    args = [
        "reproduce",
        "--env",
        "ideal",
        "--sessions",
        "3",
        "--episodes",
        "6",
        "--max-steps",
        "20000",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    assert robot_main(args) == 0
    data = load_results(out)
    ids, q = steps_matrix(data.episodes, "q")
    _, h = steps_matrix(data.episodes, "haql")
    assert ids == [0, 1, 2] and q.shape == (3, 6)
    np.testing.assert_array_equal(q[:, :4], h[:, :4])  # paired sessions
    assert h[:, 4:].mean() < q[:, 4:].mean()
    assert ("haql", 0) in data.heuristics and ("q", 0, 5) in data.paths
    report = (out / "report" / "report.md").read_text()
    assert "| 5 |" in report and "7,902" in report
    for f in ("fig21_visits_sketch.png", "fig22_heuristic.png", "fig23_learning_curve.png", "fig24_paths.png"):
        assert (out / "report" / f).stat().st_size > 1000
    # resumable: a second run finds every session done and changes nothing
    before = (out / "sessions" / "q_000.json").read_text()
    assert robot_main(args + ["--no-analysis"]) == 0
    assert "6 of 6 sessions already done" in capsys.readouterr().out
    assert (out / "sessions" / "q_000.json").read_text() == before
    # other settings into the same directory are refused
    assert robot_main(args[:-2] + ["--out", str(out), "--eta", "1"]) == 2


def _episodes():
    eps = []
    for alg, n in (("q", 40), ("haql", 6)):
        for s in range(2):
            for e in range(1, 6):
                k = n + s + e
                poses = [((0.1 * i, 0.1 * i, 0.0), (0.1 * i + 0.01, 0.1 * i, 0.0)) for i in range(k)]
                eps.append((alg, s, e, poses, True))
    return eps


def _heuristic():
    d = np.full(400, np.nan, dtype=np.float32)
    d[:20] = 0.0
    return {
        "rows": 20,
        "cols": 20,
        "cell_size": 0.5,
        "origin_x": 0.0,
        "origin_y": 0.0,
        "direction": d.tolist(),
        "iteration": [1] * 20 + [-1] * 380,
        "sketch": bytes([1] * 20 + [0] * 380),
        "eta": 5.0,
        "goal_cells": [378, 379, 398, 399],
    }


def test_bag_roundtrip_and_report(tmp_path):
    bag = tmp_path / "run.mcap"
    write_bag(bag, _episodes(), heuristic=_heuristic())
    data = load_bag(bag)
    _, q = steps_matrix(data.episodes, "q")
    _, h = steps_matrix(data.episodes, "haql")
    assert q.tolist() == [[41, 42, 43, 44, 45], [42, 43, 44, 45, 46]] and h[0, 0] == 7
    p = data.paths[("q", 0, 5)]
    assert p.shape == (45, 6) and p[3, 0] == pytest.approx(0.3) and p[3, 3] == pytest.approx(0.31)
    direction, iteration, sketch = data.heuristics[("haql", 1)]
    assert sketch.sum() == 20 and np.isfinite(direction).sum() == 20
    report = analyze_path(bag, tmp_path / "rep")
    assert "| 5 |" in report.read_text() and (tmp_path / "rep" / "fig24_paths.png").exists()
    assert "q: 45 steps (session 0)" in report.read_text()  # the episode's 45 steps, not the path rows - 1


def test_truncated_foreign_and_missing_inputs_exit_2(tmp_path, capsys):
    bag = tmp_path / "run.mcap"
    write_bag(bag, _episodes())
    raw = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) // 2])
    other = tmp_path / "text.mcap"
    other.write_text("hello")
    foreign = write_string_bag(tmp_path / "foreign.mcap")
    r = subprocess.run([sys.executable, "-m", "haql_learner.cli.analysis", str(cut)], capture_output=True, text=True)
    assert r.returncode == 2 and "truncated" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    for path, word in ((other, "not an MCAP"), (foreign, "no haql_msgs"), (tmp_path / "missing.mcap", "no such file")):
        assert analyze_main([str(path)]) == 2
        err = capsys.readouterr().err
        assert word in err and len(err.strip().splitlines()) == 1, err
    assert analyze_main([str(bag), "--out", str(tmp_path / "ok")]) == 0


def test_single_session_report_says_na_instead_of_nan(tmp_path):
    """One session per algorithm (the README's main job): no spread, no t-test -> "n/a", never "nan" or "± 0"."""
    bag = tmp_path / "one.mcap"
    write_bag(bag, [ep for ep in _episodes() if ep[1] == 0], heuristic=_heuristic())
    text = analyze_path(bag, tmp_path / "rep").read_text()
    row5 = next(line for line in text.splitlines() if line.startswith("| 5 |"))
    assert row5.startswith("| 5 | 45 ± n/a | 11 ± n/a | n/a | n/a |"), row5
    assert "nan" not in text and "no standard deviation and no t-test" in text


def test_bag_report_has_the_optimum_and_the_ratio(tmp_path):
    """V*, T* and HAQL / T* from the start poses recorded in the EpisodeSummary messages (default arena)."""
    from haql_sim.core import SimConfig, Simulator

    with Simulator(SimConfig(seed=3)) as sim:
        starts = {(s, e): tuple(sim.reset().true_pose.as_array()) for s in range(2) for e in range(1, 6)}
    bag = tmp_path / "run.mcap"
    write_bag(bag, _episodes(), heuristic=_heuristic(), starts=starts)
    data = load_bag(bag)
    assert data.episodes[0]["start_truth"] == pytest.approx(starts[(0, 1)])
    assert data.settings["goal"] == (9.25, 9.75, 9.25, 9.75)
    text = analyze_path(bag, tmp_path / "rep").read_text()
    assert "## HAQL against the optimum" in text
    pooled = next(line for line in text.splitlines() if line.startswith("| pooled |"))
    cells = [c.strip() for c in pooled.strip("|").split("|")]
    n, v, t, mean, ratio = int(cells[1]), float(cells[2]), float(cells[3]), float(cells[4]), float(cells[5])
    assert n == 2 and 5 < v < t < 60  # one HAQL episode 5 per session
    assert mean == pytest.approx(11.5) and ratio == pytest.approx(mean / t, abs=0.01)
    csv_text = (tmp_path / "rep" / "episodes.csv").read_text()
    assert "optimal_steps" in csv_text.splitlines()[0]
    no_opt = analyze_path(bag, tmp_path / "rep2", optimum=False).read_text()
    assert "against the optimum" not in no_opt


def test_figures_take_the_grid_and_goal_from_the_run_not_the_paper(tmp_path):
    """A 5 m run on 0.25 m cells (e.g. the demo room): arrows, limits and goal come from the run's own geometry."""
    import matplotlib.pyplot as plt
    import numpy as np

    from haql_learner.core import figures
    from haql_learner.core.metrics import RunData

    direction = np.full((20, 20), np.nan)
    direction[3, 4] = 0.0
    data = RunData(
        heuristics={("haql", 0): (direction, np.zeros((20, 20), int), np.ones((20, 20), bool))},
        visits={("haql", 0): np.ones((20, 20), int)},
        grid=(0.25, 0.0, 0.0),
        settings={"goal": (4.25, 4.75, 4.25, 4.75)},
    )
    assert figures._extent((20, 20), data) == (0.0, 5.0, 0.0, 5.0)
    assert figures._arena_extent(data) == (0.0, 5.0, 0.0, 5.0)  # no map: the state grid, not the 10 m arena
    saved = []
    real_savefig = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        saved.append(fig)
        return real_savefig(fig, *args, **kwargs)

    plt.Figure.savefig = keep
    try:
        assert figures.fig22_heuristic(data, tmp_path / "f22.png") is not None
    finally:
        plt.Figure.savefig = real_savefig
    ax = saved[0].axes[0]
    assert ax.get_xlim() == (0.0, 5.0) and ax.get_ylim() == (0.0, 5.0)
    quiver = next(c for c in ax.collections if type(c).__name__ == "Quiver")
    assert np.allclose(quiver.get_offsets(), [[4 * 0.25 + 0.125, 3 * 0.25 + 0.125]])  # cell (4, 3) centre
    goal = next(p for p in ax.patches if p.get_edgecolor()[0] == 1.0)
    assert goal.get_xy() == (4.25, 4.25)

"""Small-scale versions of the Sec. 6.2 experiments: protocols, runner (seeds, resume, workers), outputs, CLI."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from haql_core.experiments import map_design, protocols, reproduce_cli, runner, worlds
from haql_core.experiments.outputs import eps_greedy_optimum
from haql_core.experiments.protocols import Config, ExperimentSpec, Protocol
from haql_core.gridworld import GridWorld

from haql_core import stats

ROOM = """\
G..........
...........
...........
######.####
...........
...........
...........
...........
"""

BEFORE = """\
..........G
...........
....#......
....#......
....#......
...........
...........
"""

AFTER = """\
...........
...........
....#......
....#......
....#......
...........
G..........
"""


def _params(**kw):
    p = protocols._params(step_cap=100_000, eta=1.0, heuristic_update="once")
    p.update(kw)
    return p


def _unknown_spec(sessions=4, episodes=40):
    proto = Protocol(episodes, ROOM, heuristic_after=4)
    return ExperimentSpec("small_unknown", sessions, (Config("room", proto, _params()),), seed_index=7)


def _run(spec, out, workers=1, seed=3):
    tasks = runner.plan_tasks([spec], seed, out)
    info = runner.run_tasks(tasks, workers=workers, progress=False)
    return info, runner.load_sessions(spec, out)


def test_after_map_has_goal_lower_left():
    w = GridWorld.from_ascii(AFTER)
    assert w.goal[w.rows - 1, 0] and w.goal.sum() == 1
    assert np.array_equal(w.wall, GridWorld.from_ascii(BEFORE).wall)


def test_haql_below_q_learning_after_acceleration(tmp_path):
    spec = _unknown_spec()
    _, data = _run(spec, tmp_path)
    q, h = data["room"]["q"]["steps"], data["room"]["haql"]["steps"]
    assert q.shape == h.shape == (4, 40)
    np.testing.assert_array_equal(q[:, :4], h[:, :4])  # same seed, no heuristic yet: identical
    assert h[:, 5:].mean() < 0.5 * q[:, 5:].mean()
    t = stats.student_t_test(q[:, 5:].mean(axis=1)[:, None], h[:, 5:].mean(axis=1)[:, None])
    assert t.t[0] > 0 and t.p[0] < 0.05
    # The heuristic is built after episode 4 and points somewhere in every visited free cell.
    pol = data["room"]["haql"]["heuristic_policy"]
    assert pol.shape == (4, GridWorld.from_ascii(ROOM).n_states)
    assert (pol >= 0).sum(axis=1).min() > 30


def test_rebuilt_heuristic_after_goal_repositioning_points_to_new_goal(tmp_path):
    proto = Protocol(60, BEFORE, changed_world=AFTER, change_at=31, heuristic_after=31)
    spec = ExperimentSpec("small_goal", 3, (Config("goal", proto, _params()),), seed_index=2)
    _, data = _run(spec, tmp_path)
    after = GridWorld.from_ascii(AFTER)
    ns = after.next_state
    for pol in data["goal"]["haql"]["heuristic_policy"]:
        for s0 in after.start_states:
            s = int(s0)
            for _ in range(after.n_states):
                if after.is_goal[s]:
                    break
                assert pol[s] >= 0, f"no heuristic in state {s}"
                s = int(ns[s, pol[s]])
            assert after.is_goal[s], f"heuristic from {s0} does not reach the new goal"
    q, h = data["goal"]["q"]["steps"], data["goal"]["haql"]["steps"]
    np.testing.assert_array_equal(q[:, :31], h[:, :31])
    assert h[:, 31:].mean() < q[:, 31:].mean()
    assert h[:, 31:].mean() < 3 * after.mean_shortest_path()


def test_modified_world_is_used_from_change_episode():
    closed = ROOM.replace("######.####", "###########").replace("G", ".", 1)
    closed = "G" + closed[1:]
    # with the only door closed half the map can never reach the goal: map warns, starts only above the wall
    with pytest.warns(UserWarning):
        GridWorld.from_ascii(closed)
    proto = Protocol(12, ROOM, changed_world=closed, change_at=6, heuristic_after=5)
    with pytest.warns(UserWarning):
        rec = protocols.run_session(proto, "q", _params(), 0)
    # after the change starts are only in the three rows above the wall: short episodes
    assert rec.steps[5:].max() < rec.steps[:5].max()


def test_step_cap_is_reported_as_truncation():
    proto = Protocol(5, ROOM, heuristic_after=2)
    rec = protocols.run_session(proto, "q", _params(max_steps_per_episode=7), 1)
    assert rec.steps.max() <= 7
    np.testing.assert_array_equal(rec.truncated, rec.steps >= 7)
    assert rec.truncated.any()


def test_resume_gives_identical_results(tmp_path):
    spec = _unknown_spec(sessions=3, episodes=25)
    _, full = _run(spec, tmp_path / "full")
    tasks = runner.plan_tasks([spec], 3, tmp_path / "part")
    runner.run_tasks(tasks[:2], workers=1, progress=False)  # "killed" after two sessions
    Path(tasks[2].path).parent.mkdir(parents=True, exist_ok=True)
    Path(tasks[2].path).write_bytes(b"torn file")  # a session being written when the run died
    info = runner.run_tasks(tasks, workers=1, progress=False)
    assert info["skipped"] == 2 and info["ran"] == len(tasks) - 2
    part = runner.load_sessions(spec, tmp_path / "part")
    for algo in ("q", "haql"):
        np.testing.assert_array_equal(full["room"][algo]["steps"], part["room"][algo]["steps"])
    assert runner.run_tasks(tasks, workers=1, progress=False)["ran"] == 0


def test_results_do_not_depend_on_worker_count(tmp_path):
    spec = _unknown_spec(sessions=3, episodes=25)
    _, one = _run(spec, tmp_path / "w1", workers=1)
    _, two = _run(spec, tmp_path / "w2", workers=2)
    for algo in ("q", "haql"):
        np.testing.assert_array_equal(one["room"][algo]["steps"], two["room"][algo]["steps"])
    # sibling sessions differ, and another root seed gives other numbers
    assert not np.array_equal(one["room"]["q"]["steps"][0], one["room"]["q"]["steps"][1])
    _, other = _run(spec, tmp_path / "s9", seed=9)
    assert not np.array_equal(one["room"]["q"]["steps"], other["room"]["q"]["steps"])


def test_other_settings_in_same_directory_are_refused(tmp_path):
    spec = _unknown_spec(sessions=2, episodes=10)
    _run(spec, tmp_path)
    cfg = spec.configs[0]
    changed = replace(spec, configs=(replace(cfg, params=_params(eta=5.0)),))
    with pytest.raises(runner.ResultsMismatch, match="other settings"):
        runner.pending_tasks(runner.plan_tasks([changed], 3, tmp_path))


def test_session_seed_is_the_spawned_child():
    ss = runner.session_seed(42, 2, 5, 7)
    ref = np.random.SeedSequence(42).spawn(3)[2].spawn(6)[5].spawn(8)[7]
    np.testing.assert_array_equal(ss.generate_state(4), ref.generate_state(4))


def test_shipped_maps_are_the_designed_ones():
    designed = map_design.designed_maps()
    assert sorted(n[:-4] for n in designed) == worlds.map_names()
    for name, text in designed.items():
        assert worlds.map_text(name[:-4]) == text
        w = worlds.load_world(name[:-4])
        assert (w.rows, w.cols) == (55, 55)
        assert w.n_unreachable == 0
    for room in worlds.ROOM_CONFIGS:
        assert worlds.load_world(room).goal[0, 0]
    op, cl = worlds.load_world("modified_env_open"), worlds.load_world("modified_env_closed")
    diff = np.argwhere(op.wall != cl.wall)
    assert len(diff) == map_design.DOOR and (diff[:, 1] >= 55 - map_design.DOOR).all()  # the right hallway
    assert op.wall[27, 0] == 0 and op.wall[27, 54] == 0 and cl.wall[27, 54]
    # Sec. 6.2.2 design: closing the right hallway must make the pre-change heuristic partly wrong -- a
    # substantial region below the wall, right of the divider, went through the right hallway
    mm = worlds.heuristic_mismatch(op, cl)
    assert 0.10 < mm.wrong_fraction < 0.20 and 0.10 < mm.longer_fraction < 0.20
    r, c = np.divmod(np.flatnonzero(mm.wrong), 55)
    assert (r > 27).all() and (c > map_design.MODIFIED_ENV_DIVIDER[0]).all()
    assert cl.mean_shortest_path() > op.mean_shortest_path()


def test_heuristic_mismatch_hand_map():
    # one horizontal wall, hallways at both ends: the right one is never strictly shorter, so closing it only
    # makes the heuristic wrong in the corner cell below it, where N (first of the equal actions N, W) was taken
    op = GridWorld.from_ascii("G....\n.###.\n.....\n")
    cl = GridWorld.from_ascii("G....\n.####\n.....\n")
    mm = worlds.heuristic_mismatch(op, cl)
    assert mm.states == mm.with_heuristic == cl.start_states.size == 10
    np.testing.assert_array_equal(np.flatnonzero(mm.wrong), [cl.state(2, 4)])
    assert not mm.longer.any() and mm.wrong_fraction == pytest.approx(1 / 10)
    # with a divider below the wall the route of the cell below the hallway gets longer (6 -> 8); the cell
    # under it has two equally short routes (7) and took N towards the right hallway, wrong after the change
    op2 = GridWorld.from_ascii("G....\n.###.\n..#..\n.....\n")
    cl2 = GridWorld.from_ascii("G....\n.####\n..#..\n.....\n")
    mm2 = worlds.heuristic_mismatch(op2, cl2)
    np.testing.assert_array_equal(np.flatnonzero(mm2.wrong), [cl2.state(2, 4), cl2.state(3, 4)])
    np.testing.assert_array_equal(np.flatnonzero(mm2.longer), [cl2.state(2, 4)])
    # a session's own policy: states without a heuristic action are not counted
    none = np.full(op.n_states, -1, dtype=np.int8)
    mm3 = worlds.heuristic_mismatch(op, cl, none)
    assert mm3.with_heuristic == 0 and not mm3.wrong.any() and mm3.wrong_fraction == 0.0


def test_report_wording_when_no_range_is_significant():
    from haql_core.experiments import report

    assert report._all_sig_from(None) == "no episode range from which every episode is significant"
    assert report._all_sig_from(1234) == "every episode significant from episode 1,234 on"
    assert "never" not in report._majority_from(None)
    b, a = worlds.load_world("goal_repositioning_before"), worlds.load_world("goal_repositioning_after")
    assert b.goal[0, 54] and a.goal[54, 0] and np.array_equal(a.wall, b.wall)


def test_paper_specs():
    specs = protocols.experiment_specs(["6.2.1", "6.2.2", "6.2.3"])
    s1, s2, s3 = specs
    assert len(s1.configs) == 9 and s1.sessions == 30 and s1.configs[0].protocol.heuristic_after == 9
    assert s2.configs[0].protocol.change_at == 10 and s2.configs[0].protocol.heuristic_after == 9
    p3 = s3.configs[0].protocol
    assert (p3.episodes, p3.change_at, p3.heuristic_after) == (10000, 5000, 5000)
    assert s3.configs[0].params["eta"] == 1.0 and s3.configs[0].params["heuristic_update"] == "once"
    assert {c.params["eta"] for c in s3.configs[1:]} >= {10.0, 100.0}
    assert all(c.seed_index == 0 and c.algorithms == ("haql",) for c in s3.configs[1:])
    with pytest.raises(ValueError, match="heuristic is built"):
        protocols.experiment_specs(["6.2.3"], episodes={"6.2.3": 100})


def test_eps_greedy_optimum_hand_value():
    w = GridWorld.from_ascii(".G\n")
    # from the only start, E reaches the goal with prob (1 - eps) + eps/4; expected steps 1 / that
    assert eps_greedy_optimum(w, 0.1) == pytest.approx(1.0 / 0.925)
    assert eps_greedy_optimum(w, 0.0) == pytest.approx(1.0)


def test_cli_small_run_writes_everything(tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["6.2.2", "--sessions", "2", "--episodes", "15", "--workers", "1", "--out", str(out), "--no-progress"]
    assert reproduce_cli.main(argv) == 0
    d = out / "6.2.2"
    for f in (
        "config.json",
        "episode_stats.csv",
        "ttest.csv",
        "raw_sessions.npz",
        "fig13_modified_env_maps.png",
        "fig14_heuristic_vs_optimal.png",
        "fig15_modified_env.png",
        "fig16_ttest_modified_env.png",
    ):
        assert (d / f).stat().st_size > 0, f
    lines = (d / "episode_stats.csv").read_text().splitlines()
    assert lines[0].startswith("experiment,group,algorithm,episode,sessions,mean,std,ci95_low,ci95_high")
    assert len(lines) == 1 + 2 * 15
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["seed"] == 0 and "numpy" in cfg["versions"] and "git_commit" in cfg
    rep = (out / "report.md").read_text()
    assert "6.2.2" in rep and "pooled variance" in rep
    raw = np.load(d / "raw_sessions.npz")
    assert raw["modified_env__q__steps"].shape == (2, 15)
    assert "4 sessions run (0 reused)" in capsys.readouterr().out
    # everything is stored for a rerun; other settings in the same directory are a clean error
    specs = protocols.experiment_specs(["6.2.2"], sessions=2, episodes={"6.2.2": 15})
    assert runner.pending_tasks(runner.plan_tasks(specs, 0, out)) == []
    assert reproduce_cli.main(argv + ["--eta", "3"]) == 2
    assert "other settings" in capsys.readouterr().err


def test_cli_bad_settings_exit_2(tmp_path, capsys):
    assert reproduce_cli.main(["6.2.3", "--episodes", "100", "--out", str(tmp_path)]) == 2
    assert "--move-episode" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        reproduce_cli.main(["6.2.3", "--variants", "bogus"])
    assert e.value.code == 2


def test_add_subparser_wires_run():
    import argparse

    p = argparse.ArgumentParser(prog="haql-grid")
    sub = p.add_subparsers(dest="command")
    reproduce_cli.add_subparser(sub)
    args = p.parse_args(["reproduce", "all", "--sessions", "5", "--workers", "2", "--seed", "4"])
    assert args.func is reproduce_cli.run and args.sessions == 5 and args.experiment == "all"


def test_significance_run_helpers():
    from haql_core.experiments.outputs import _first_all_significant, _first_majority

    sig = np.array([0, 0, 1, 0, 1, 1, 1, 1], dtype=bool)
    assert _first_all_significant(sig, 1) == 5
    assert _first_all_significant(sig, 6) == 6
    assert _first_all_significant(np.array([1, 1, 0], dtype=bool), 1) is None
    # windows of 2: [0,0],[0,1],[1,0],[0,1],[1,1],[1,1],[1,1] -> > 50 % from the window starting at episode 5
    assert _first_majority(sig, 1, window=2) == 5


def test_tables_agree_with_raw_sessions(tmp_path):
    import csv

    from haql_core.experiments import analysis

    spec = _unknown_spec(sessions=3, episodes=12)
    _, data = _run(spec, tmp_path)
    analysis.write_tables(spec, data, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "episode_stats.csv")))
    q = data["room"]["q"]["steps"]
    r = next(r for r in rows if r["algorithm"] == "q" and r["episode"] == "7")
    assert float(r["mean"]) == pytest.approx(q[:, 6].mean(), rel=1e-5)
    assert float(r["std"]) == pytest.approx(q[:, 6].std(ddof=1), rel=1e-5)
    t_rows = list(csv.DictReader(open(tmp_path / "ttest.csv")))
    ref = stats.student_t_test(q, data["room"]["haql"]["steps"])
    assert float(t_rows[11]["t"]) == pytest.approx(ref.t[11], rel=1e-5) and int(t_rows[11]["df"]) == 4


def test_truncated_session_file_is_moved_aside_and_rerun_identically(tmp_path, capsys):
    """Issue 17: a truncated .npz (its key still readable or not) is not 'done': named, moved to corrupt/, rerun."""
    spec = _unknown_spec(sessions=3, episodes=25)
    _, full = _run(spec, tmp_path / "full")
    tasks = runner.plan_tasks([spec], 3, tmp_path / "part")
    runner.run_tasks(tasks, workers=1, progress=False)
    victims = [Path(tasks[1].path), Path(tasks[4].path)]
    for i, p in enumerate(victims):
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2] if i == 0 else data[:-40])  # cut in the middle / only the zip index
    info = runner.run_tasks(tasks, workers=1, progress=False)
    err = capsys.readouterr().err
    assert info["ran"] == 2 and info["skipped"] == len(tasks) - 2
    for p in victims:
        assert str(p) in err and (p.parent / "corrupt" / p.name).exists()
    part = runner.load_sessions(spec, tmp_path / "part")
    for algo in ("q", "haql"):
        np.testing.assert_array_equal(full["room"][algo]["steps"], part["room"][algo]["steps"])

"""``haql-grid`` / ``python -m haql_core``: the command-line contract and one-line errors with exit code 2."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from haql_core.cli import main

SRC = Path(__file__).resolve().parents[2] / "src" / "haql_core"
MAP = "......G\n.###...\n.......\n"


def _run(*args):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "haql_core", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


@pytest.fixture
def map_file(tmp_path):
    p = tmp_path / "room.txt"
    p.write_text(MAP)
    return p


def test_learn_json_contract_subprocess(map_file, capsys):
    args = [
        "learn",
        "--map",
        str(map_file),
        "--algo",
        "haql",
        "--sessions",
        "3",
        "--episodes",
        "12",
        "--accel-episode",
        "5",
        "--seed",
        "4",
        "--json",
    ]
    r = _run(*args)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["mean_steps"]) == len(out["std_steps"]) == 12
    assert out["env_steps"] == round(sum(out["mean_steps"]) * 3)
    assert out["seconds"] >= 0 and out["truncated_episodes"] == 0
    # same arguments in-process (no second interpreter start-up): identical numbers
    assert main(args) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["mean_steps"] == out["mean_steps"]


def test_learn_in_process_all_algos_and_params(map_file, capsys):
    for algo in ("q", "sarsa", "hasarsa"):
        args = [
            "learn",
            "--map",
            str(map_file),
            "--algo",
            algo,
            "--sessions",
            "2",
            "--episodes",
            "4",
            "--json",
        ]
        args += [
            "--alpha",
            "0.5",
            "--gamma",
            "0.9",
            "--epsilon",
            "0.2",
            "--eta",
            "0.5",
            "--goal-reward",
            "1",
            "--step-reward",
            "-0.5",
        ]
        assert main(args) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["params"]["alpha"] == 0.5 and out["params"]["step_reward"] == -0.5


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("..G\n..\n", ":2: ragged"),
        ("..G\n.?.\n", ":2: unknown character"),
        ("...\n", ":1: map has no goal"),
        ("G#.\n##.\n", "no goal is reachable"),
    ],
)
def test_bad_maps_exit_2_one_line(tmp_path, text, fragment, capsys):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    assert main(["learn", "--map", str(p), "--episodes", "1", "--sessions", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(p) in err and fragment in err


@pytest.mark.parametrize(
    "bad",
    [
        ["--epsilon", "1.5"],
        ["--episodes", "-1"],
        ["--gamma", "1"],
        ["--sessions", "0"],
        ["--alpha", "abc"],
    ],
)
def test_bad_parameters_exit_2(map_file, bad, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["learn", "--map", str(map_file), *bad])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and bad[0] in err


def test_unreachable_cells_warn(tmp_path, capsys):
    p = tmp_path / "w.txt"
    p.write_text("G.#.\n..#.\n")
    assert main(["learn", "--map", str(p), "--episodes", "2", "--sessions", "1", "--json"]) == 0
    assert "warning" in capsys.readouterr().err


def test_bench_json(map_file, capsys):
    assert main(["bench", "--map", str(map_file), "--seconds", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("q", "haql", "sarsa", "hasarsa", "python_reference_q"):
        assert out[k]["steps_per_second"] > 0 and out[k]["env_steps"] > 0


def test_fig61_writes_figures_and_numbers(tmp_path, capsys):
    p = tmp_path / "m.txt"
    p.write_text(MAP)  # small: the first Q-learning episode ends before 100 steps
    out = tmp_path / "fig"
    assert (
        main(
            [
                "fig61",
                "--out",
                str(out),
                "--map",
                str(p),
                "--structure-episodes",
                "20",
                "--panels",
                "4",
            ]
        )
        == 0
    )
    names = {f.name for f in out.iterdir()}
    for f in (
        "fig4_optimal_policy.png",
        "fig5_structure.png",
        "fig6_propagation_1goal.png",
        "fig7_propagation_4goals.png",
        "fig8_heuristics.png",
        "fig9_multigoal_free_room.png",
        "fig61.json",
        "fig61_arrays.npz",
    ):
        assert f in names
    summary = json.loads((out / "fig61.json").read_text())
    from haql_core.gridworld import GridWorld

    # the map is fully explored after 20 episodes, so backpropagation reaches the BFS radius
    assert summary["structure"]["cells_known"] == summary["structure"]["free_cells"]
    assert summary["backprop_1goal"]["iterations"] == GridWorld.load(p).goal_distance.max()
    assert summary["heuristic_vs_optimal"]["fraction_pi_H_optimal"] == 1.0
    # Fig. 5: "after 100 training steps" -- exactly 100, over as many episodes as that takes
    assert summary["structure"]["steps_short_run"] == 100


def test_learn_on_a_thin_wall_maze_is_auto_detected(tmp_path, capsys):
    p = tmp_path / "maze.txt"
    p.write_text("+-+-+-+\n|   |G|\n+ +-+ +\n|     |\n+-+-+-+\n")
    assert (
        main(
            [
                "learn",
                "--map",
                str(p),
                "--algo",
                "haql",
                "--sessions",
                "4",
                "--episodes",
                "40",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["shortest_path_mean"] == pytest.approx((4 + 5 + 3 + 2 + 1) / 5)  # 5 start cells
    # after acceleration the learner follows the detour around the thin walls
    assert sum(out["mean_steps"][20:]) / 20 < 2 * out["shortest_path_mean"]


def test_alpha_above_one_rejected(map_file, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["learn", "--map", str(map_file), "--alpha", "1.5"])
    assert exc.value.code == 2 and "--alpha" in capsys.readouterr().err


def test_maze_with_bom_and_leading_blank_line_is_auto_detected(tmp_path, capsys):
    p = tmp_path / "maze.txt"
    p.write_bytes("\ufeff\r\n+-+-+-+\r\n|   |G|\r\n+ +-+ +\r\n|     |\r\n+-+-+-+\r\n".encode())
    assert main(["learn", "--map", str(p), "--algo", "q", "--sessions", "1", "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["shortest_path_mean"] == pytest.approx(3.0)


def test_maze_blank_line_inside_exits_2_naming_the_line(tmp_path, capsys):
    p = tmp_path / "maze.txt"
    p.write_text("+-+-+-+\n|   |G|\n\n\n+ +-+ +\n|     |\n+-+-+-+\n")
    assert main(["learn", "--map", str(p), "--episodes", "1", "--sessions", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{p}:3: blank line" in err

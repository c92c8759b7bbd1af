"""Issue 13: one spelling per concept across the CLIs, config flags built from the config dataclasses; the older
spellings (--algo, --accel-episode, --step-cap, --param, --geometry) are accepted as aliases."""

import argparse
import dataclasses

from haql_core.params import ParamError, add_config_arguments, build_config, config_values, params_from_dataclass
from haql_learner.core.learner import LearnerConfig, learner_parameters


def _flags(parser) -> set[str]:
    out = set()
    for action in parser._actions:
        out.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub, subparser in action.choices.items():
                out.update(f"{sub} {s}" for s in _flags(subparser))
    return out


def test_every_learner_config_field_is_a_flag_of_haql_robot_and_haql_launch():
    from haql_learner.cli import driver, launcher

    names = [f.name for f in dataclasses.fields(LearnerConfig) if f.name != "algorithm"]
    robot, launch = _flags(driver._parser()), _flags(launcher._parser())
    for name in names:
        flag = "--" + name.replace("_", "-")
        assert {f"run {flag}", f"reproduce {flag}"} <= robot and flag in launch, name
    a = driver._parser().parse_args(["run", "--goal-reward", "500", "--heuristic-tie-break", "order"])
    d = driver._learner_dict(a)
    assert set(d) == set(names) and d["goal_reward"] == 500.0 and d["heuristic_tie_break"] == "order"
    assert LearnerConfig.from_dict(driver._learner_dict(driver._parser().parse_args(["run"]))) == LearnerConfig(
        algorithm=LearnerConfig.algorithm
    )


def test_old_spellings_are_aliases_of_the_new_ones():
    from haql_core.cli import build_parser
    from haql_learner.cli import launcher

    g = build_parser()
    new = g.parse_args(["learn", "--map", "m", "--algorithm", "q", "--acceleration-episode", "3"])
    old = g.parse_args(["learn", "--map", "m", "--algo", "q", "--accel-episode", "3"])
    assert (new.algo, new.accel_episode) == (old.algo, old.accel_episode) == ("q", 3)
    assert g.parse_args(["reproduce", "all", "--max-steps", "7"]).step_cap == 7
    assert g.parse_args(["reproduce", "all", "--step-cap", "7"]).step_cap == 7
    p = launcher._parser()
    a = p.parse_args(["--set", "alpha=0.2", "--param", "gamma=0.9", "--geometry", "cells_x=10"])
    _, learner, geometry, _ = launcher._check_flags(a)
    assert (learner["alpha"], learner["gamma"], geometry) == (0.2, 0.9, {"cells_x": 10})


def test_config_flags_carry_the_field_description_and_refuse_in_one_line():
    p = argparse.ArgumentParser()
    add_config_arguments(p, LearnerConfig)
    help_text = " ".join(p.format_help().split())
    for name, param in params_from_dataclass(LearnerConfig).items():
        assert " ".join(param.doc.split())[:30] in help_text, name
        assert param.doc and "see README" not in param.doc, name
    values = config_values(p.parse_args(["--gamma", "1.0"]), LearnerConfig)
    try:
        build_config(LearnerConfig, learner_parameters(), values)
    except ParamError as exc:
        assert "gamma" in str(exc) and "\n" not in str(exc)
    else:
        raise AssertionError("gamma = 1 accepted")

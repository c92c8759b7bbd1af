"""``report.md``: each claim of Bianchi et al. (2008), Sec. 6.2, next to what this run measured."""

# ruff: noqa: E501  (markdown table templates: one table row per source line reads better than wrapped strings)

from __future__ import annotations

from pathlib import Path

import numpy as np

from haql_core import stats


def _f(x, nd=1) -> str:
    if x is None:
        return "never"
    if isinstance(x, float) and not np.isfinite(x):
        return "n/a"
    return f"{x:,.{nd}f}"


def _all_sig_from(first) -> str:
    """Where every later episode is significant: ``first`` is a 1-based episode or None (no such range)."""
    if first is None:
        return "no episode range from which every episode is significant"
    return f"every episode significant from episode {first:,} on"


def _majority_from(first, window: int = 20) -> str:
    """Where every later ``window``-episode window has a significant majority (None: no such range)."""
    if first is None:
        return f"no episode range from which every {window}-episode window has a significant majority"
    return f"every {window}-episode window has a significant majority from episode {first:,} on"


def _pct(x) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _trunc_lines(tr: dict) -> list[str]:
    """Truncation summary: totals per algorithm, then every group that had a truncated episode."""
    lines = ["| group / algorithm | truncated episodes | sessions with a truncated episode |", "|---|---|---|"]
    per_algo: dict = {}
    for k, v in tr.items():
        group, algo = k.split("/")
        if group == "all":
            continue
        t = per_algo.setdefault(algo, [0, 0, 0])
        t[0] += v["episodes"]
        t[1] += v["sessions"]
        t[2] += v["of"]
        if v["episodes"]:
            lines.append(f"| {k} | {v['episodes']} | {v['sessions']} of {v['of']} |")
    for algo, (e, s, n) in per_algo.items():
        lines.append(f"| **total {algo}** | {e} | {s} of {n} |")
    return lines


def section_unknown_env(m: dict, cap: int) -> str:
    """Sec. 6.2.1."""
    L = [
        "## 6.2.1 Navigation in an unknown environment (Figs 10-12)",
        "",
        (
            f"{m['n']} sessions per algorithm (9 maps x {m['n'] // 9}), {m['episodes']} episodes, heuristic built at the end of "
            f"episode {m['acc'] - 1} and used from episode {m['acc']}. Maps: [fig10_maps.png](6.2.1/fig10_maps.png)."
        ),
        "",
        "![Fig 11](6.2.1/fig11_unknown_env.png)",
        "![Fig 12](6.2.1/fig12_ttest_unknown_env.png)",
        "",
        "| paper (Sec. 6.2.1) | measured |",
        "|---|---|",
        (
            f'| HAQL "starts using an optimal policy immediately after acceleration, executing the minimum number of steps '
            f'to reach the goal after the 10th episode" | HAQL mean {_f(m["haql_acc_ep"])} steps in episode {m["acc"]}, '
            f"{_f(m['haql_after'])} over episodes {m['acc']}-{m['episodes']} (last {m['tail']}: {_f(m['haql_last'])}); the "
            f"minimum (mean shortest path from a random start, 9 maps) is {_f(m['optimum'])}, i.e. HAQL is "
            f"{_f(100 * (m['haql_after'] / m['optimum'] - 1))} % above it. The optimal policy itself, executed ε-greedily "
            f"(ε = 0.1), needs {_f(m['eps_optimum'])} on average ({_f(100 * (m['eps_optimum'] / m['optimum'] - 1))} % above "
            "the shortest path): that is the floor for any ε-greedy learner. |"
        ),
        (
            f'| "Q-Learning keeps on looking for a best action policy" | Q-learning mean {_f(m["q_acc_ep"])} steps in '
            f"episode {m['acc']}, {_f(m['q_100'])} in episode 100, {_f(m['q_last'])} over the last {m['tail']} episodes. |"
        ),
        f'| "from the tenth iteration onwards [...] remarkably distinct behavior [...] significance level of 0.01 %" '
        f"(Fig 12) | \\|T\\| above the 0.01 % bound ({_f(m['bound'], 2)}, df = {m['df']}) with HAQL better in "
        f"{_pct(m['sig_frac'])} of episodes {m['acc']}-{m['episodes']}; {_all_sig_from(m['sig_first_all'])}."
        + (f" Not significant: episodes {', '.join(map(str, m['nonsig_after_acc']))}." if m["nonsig_after_acc"] else "")
        + " |",
        f'| episodes 1-{m["acc"] - 1}: HAQL "behaves similarly to Q-Learning" | '
        + (
            "identical step counts (same session seeds, no heuristic yet). |"
            if m["pre_identical"]
            else "different step counts. |"
        ),
        "",
        "Per configuration (mean steps):",
        "",
        (
            f"| map | shortest path | ε-greedy optimum | HAQL episodes {m['acc']}-{m['episodes']} | HAQL last {m['tail']} | Q-learning last {m['tail']} | "
            "episodes significant (0.01 %) |"
        ),
        "|---|---|---|---|---|---|---|",
    ]
    for r in m["per_config"]:
        L.append(
            f"| {r['config']} | {_f(r['optimum'])} | {_f(r['eps_optimum'])} | {_f(r['haql_after'])} | {_f(r['haql_last'])} | {_f(r['q_last'])} | "
            f"{_pct(r['sig_frac'])} |"
        )
    L += ["", f"Step cap {cap:,} steps per episode:", "", *_trunc_lines(m["truncation"]), ""]
    return "\n".join(L)


def section_modified_env(m: dict, cap: int) -> str:
    """Sec. 6.2.2."""
    acc = m["acc"]
    nonsig = m["nonsig_after_acc"]
    nonsig_txt = (
        f" Not significant: {m['nonsig_after_acc_count']} episodes"
        + (
            f" ({', '.join(map(str, nonsig))}{', ...' if m['nonsig_after_acc_count'] > len(nonsig) else ''})"
            if nonsig
            else ""
        )
        + "."
        if m["nonsig_after_acc_count"]
        else ""
    )
    worse = m["haql_acc_ep"] > m["haql_before"]
    L = [
        "## 6.2.2 Navigation in a modified environment (Figs 13-16)",
        "",
        (
            f"{m['n']} sessions per algorithm, {m['episodes']} episodes; the right hallway is closed at the start of episode "
            f"{acc}, the heuristic is built at the end of episode {acc - 1} from the structure seen before. "
            "Maps: [fig13_modified_env_maps.png](6.2.2/fig13_modified_env_maps.png). Besides the horizontal wall with "
            "hallways at both ends (Fig 13), our map has a secondary wall hanging from it in the lower half, with a door "
            "at the bottom: from the lower-right room near the wall the right hallway is the shortest route before the "
            f"change, so closing it lengthens the shortest path of {_pct(m['design_longer_fraction'])} of the "
            f"{m['design_states']:,} start states (mean shortest path {_f(m['optimum_open'])} -> {_f(m['optimum'])} steps)."
        ),
        "",
        "![Fig 14](6.2.2/fig14_heuristic_vs_optimal.png)",
        "![Fig 15](6.2.2/fig15_modified_env.png)",
        "![Fig 16](6.2.2/fig16_ttest_modified_env.png)",
        "",
        "| paper (Sec. 6.2.2) | measured |",
        "|---|---|",
        (
            f'| the extracted heuristic "is very similar to the optimal policy for the environment with closed hallway" '
            f"(Fig 14) | the heuristic action of {_pct(m['heuristic_wrong_fraction'])} of the states that have one is not an "
            f"optimal action of the modified map ({_f(m['heuristic_wrong_states'])} states per session, mean over sessions; "
            f"{_pct(m['heuristic_wrong_lower_right'])} of them in the lower-right quadrant, leading to the closed "
            f"hallway); {_pct(m['heuristic_agreement'])} agree with the optimal policy. With full knowledge of the map "
            f"the heuristic would be wrong in {m['design_wrong_states']:,} states ({_pct(m['design_wrong_fraction'])}). |"
        ),
        (
            f'| "at the start of the acceleration process [...] a worsening of performance occurs" | HAQL mean '
            f"{_f(m['haql_before'])} steps in episode {acc - 1} (still plain Q-learning: no heuristic yet), "
            f"{_f(m['haql_acc_ep'])} in episode {acc} (Q-learning {_f(m['q_acc_ep'])}, p = {m['p_acc_ep']:.2f}): "
            + (f"more than in episode {acc - 1}. " if worse else f"not more than in episode {acc - 1}. ")
            + f"In episode {acc} {m['haql_acc_ep_long']} of {m['n']} HAQL sessions took more than 10 x the shortest path "
            f"({_f(m['optimum'])}), the longest {m['haql_acc_ep_max']:,} steps. "
            + f"Episodes {acc}-59: HAQL {_f(m['haql_to60'])} on average (Q-learning {_f(m['q_to60'])}). |"
        ),
        (
            f'| "from the 60th iteration onward the majority of the results is significantly distinct [...] confidence '
            f'level of at least 95 %" (Fig 16) | HAQL significantly better (p < 0.05) in {_pct(m["sig_frac_from60"])} of '
            f"episodes 60-{m['episodes']} ({_pct(m['sig_frac_before60'])} of episodes {acc}-59); "
            f"{_majority_from(m['sig_first_majority'])}; {_all_sig_from(m['sig_first_all'])}.{nonsig_txt} |"
        ),
        (
            f'| HAQL "overcomes" the partly wrong heuristic | HAQL mean {_f(m["haql_after"])} steps over episodes '
            f"{acc}-{m['episodes']}, {_f(m['haql_last'])} in the last 10 % (median episode {_f(m['haql_last_median'])}); Q-learning {_f(m['q_last'])} in the last 10 %;"
            f" shortest path {_f(m['optimum'])}, optimal policy run ε-greedily {_f(m['eps_optimum'])}. |"
        ),
        "",
        (
            "Note: with only one horizontal wall and the goal in a corner (our first design), a path through the right "
            "hallway is never strictly shorter than one through the left hallway on a 4-connected grid, so the "
            "heuristic was wrong in only ~3 cells, HAQL showed no worsening at all and was significant from episode 10. "
            "The secondary wall makes the heuristic partly wrong, as the paper intends; how much the closure hurts "
            "depends on the map, and the paper's map is not published. H is computed once (Sec. 6.2), so the wrong "
            "heuristic actions keep their bonus: HAQL ignores them only where Q has learned that they are worse by more "
            "than H (>= η = 1). A heuristic action that now runs into the closed hallway never gets there: its "
            "Q-learning fixed point −1 + γ max Q(s, ·) is only 1 + (1 − γ) V(s) < 1 below the best action while "
            "V(s) < 0, so in the cells right below the closed hallway only ε-exploration gets the agent out."
        ),
        "",
        f"Step cap {cap:,} steps per episode:",
        "",
        *_trunc_lines(m["truncation"]),
        "",
    ]
    return "\n".join(L)


def _trap_note(move_steps: list, h5: np.ndarray, mv: int) -> str:
    """Episode-``mv`` lengths of the sessions with very long later episodes, and what they suggest."""
    if not move_steps:
        return ""
    note = f"; episode {mv} of these sessions took {', '.join(f'{x:,}' for x in move_steps)} steps"
    if max(move_steps) < 0.01 * float(np.median(h5)):
        note += (
            " (they started next to the new goal), so H was built before the long search had lowered Q everywhere and "
            "the old goal's region kept its high values"
        )
    return note


def section_goal_repositioning(m: dict, cap: int) -> str:
    """Sec. 6.2.3."""
    base = m["rows"][0]
    q5, h5 = m["q_move"], m["h_move"]
    mv = m["move"]
    L = [
        "## 6.2.3 Navigation with goal repositioning (Figs 17, 18)",
        "",
        (
            f"{m['n']} sessions per algorithm, {m['episodes']} episodes; goal moved from the upper-right to the lower-left "
            f"corner at the start of episode {mv}; HAQL builds its heuristic at the end of episode {mv} from the structure "
            f"it knows and the new goal. Default run: {base['label']}."
        ),
        "",
        "![Fig 17](6.2.3/fig17_goal_repositioning.png)",
        "![Fig 18](6.2.3/fig18_ttest_goal_repositioning.png)",
        "",
        "| paper (Sec. 6.2.3) | measured |",
        "|---|---|",
        f'| "HAQL has performance similar to Q-Learning up to the 5000th episode" | mean of episodes {mv - 100}-{mv - 1}: '
        f"Q-learning {_f(m['q_before'])}, HAQL {_f(m['h_before'])} (shortest path {_f(m['optimum_before'])}); "
        + ("step counts identical (same seeds, no heuristic yet). |" if m["pre_identical"] else "not identical. |"),
        (
            f'| "both Q-Learning and HAQL need around 1 million steps to reach the new goal position" | episode {mv}: '
            f"Q-learning mean {_f(q5.mean() / 1e6, 2)} M (min {_f(q5.min() / 1e6, 2)} M, max {_f(q5.max() / 1e6, 2)} M), HAQL "
            f"mean {_f(h5.mean() / 1e6, 2)} M (min {_f(h5.min() / 1e6, 2)} M, max {_f(h5.max() / 1e6, 2)} M); "
            f"{m['move_truncated']} of these {2 * m['n']} episodes hit the step cap. A session whose start cell lies next "
            "to the new goal has a short episode 5000 (the mean includes them). |"
        ),
        (
            f"| the rebuilt heuristic leads to the new goal | following π^H from every start cell reaches the new goal "
            f"from {_pct(m['heuristic_reach'])} of them (mean over sessions). |"
        ),
        (
            f'| "HAQL always performs the minimum number of steps required for reaching the goal" from episode {mv + 1} | '
            f"HAQL mean {_f(base['after_mean'])} steps over episodes {mv + 1}-{m['episodes']} (median of session means "
            f"{_f(base['after_median_session'])}; shortest path {_f(m['optimum_after'])}, optimal policy run ε-greedily "
            f"{_f(m['eps_optimum_after'])}); longest episode {base['max_after']:,} "
            f"steps; {base['sessions_long']} of {m['n']} sessions had an episode > 100 x the shortest path, "
            f"{base['trunc_sessions']} hit the step cap ({base['trunc_episodes']} episodes)"
            + _trap_note(base["long_sessions_move_steps"], h5, mv)
            + ". Q-learning: "
            f"{_f(m['q_after_first100'])} steps in episodes {mv + 1}-{mv + 100}, {_f(m['q_last'])} in the last 10 %. |"
        ),
        f'| "From the 5001st iteration results are significantly different, with a level of confidence of more than '
        f'99 %" (Fig 18) | HAQL significantly better (p < 0.01) in {_pct(base["sig_frac"])} of episodes '
        f"{mv + 1}-{m['episodes']} ("
        + ", ".join(f"{_pct(fr)} of {a}-{b}" for a, b, fr in base["sig_windows"])
        + f"); {_all_sig_from(base['sig_first_all'])}. Late episodes are not always "
        "significant because Q-learning relearns and its occasional long episodes make its variance large. |",
        "",
    ]
    if len(m["rows"]) > 1:
        L += [
            "### What restores the claim (HAQL variants; same seeds, Q-learning shared)",
            "",
            "![variants](6.2.3/fig17_goal_repositioning_variants.png)",
            "![variants t](6.2.3/fig18_ttest_goal_repositioning_variants.png)",
            "",
            (
                f"| HAQL setting | mean steps {mv + 1}-{m['episodes']} | median session mean | last 10 % | longest episode | "
                f"sessions > 100 x shortest | sessions at the cap | episodes significant (1 %) |"
            ),
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in m["rows"]:
            L.append(
                f"| {r['label']} | {_f(r['after_mean'])} | {_f(r['after_median_session'])} | {_f(r['last_mean'])} | "
                f"{r['max_after']:,} | {r['sessions_long']} | {r['trunc_sessions']} | {_pct(r['sig_frac'])} |"
            )
        L.append("")
    L += [f"Step cap {cap:,} steps per episode:", "", *_trunc_lines(m["truncation"]), ""]
    return "\n".join(L)


def write_report(path: Path, measured: dict, settings: dict, timing: dict) -> None:
    """Write ``report.md`` for the experiments in ``measured`` (name -> numbers from :mod:`.outputs`)."""
    L = [
        "# Reproduction of Bianchi et al. (2008), Sec. 6.2 (grid-world experiments)",
        "",
        f"Command: `{settings.get('command', '')}`  ",
        (
            f"Seed {settings.get('seed')}, git commit {settings.get('git_commit')}. "
            "Parameters (Sec. 6.2): α = 0.1, γ = 0.99, ε = 0.1, reward +10 at the goal and −1 per action, random start "
            'cell each episode, Q initialised to 0; HAQL uses "Heuristics from Exploration" (Structure from Exploration '
            "+ Heuristic Backpropagation) and H from Eq. (12)."
        ),
        "",
        (
            f"Statistics: per-episode mean and standard deviation over sessions, 95 % confidence interval of the mean "
            f"(t distribution); {stats.T_TEST_NAME}; t is Q-learning minus HAQL, so t > 0 means HAQL needs fewer steps. "
            "Tables: `<experiment>/episode_stats.csv`, `<experiment>/ttest.csv`; raw sessions: `<experiment>/raw_sessions.npz` "
            "and `<experiment>/sessions/`."
        ),
        "",
    ]
    runs = [r for r in (timing or {}).get("history", []) if r.get("ran")]
    if runs:
        L.append("Run time (this machine, shared with other jobs; noisy):")
        L.append("")
    for run in runs:
        if run.get("ran"):
            L.append(
                f"- {run['started_utc']}: `{run['command']}` ran {run['ran']} sessions ({run['skipped']} reused) in "
                f"{run['seconds']:.0f} s wall clock on {run['workers']} worker(s), {run['steps'] / 1e6:,.0f} M environment "
                f"steps; analysis {run.get('analysis_seconds', 0):.0f} s."
            )
    L.append("")
    cap = settings.get("step_cap", 0)
    if "6.2.1" in measured:
        L.append(section_unknown_env(measured["6.2.1"], cap))
    if "6.2.2" in measured:
        L.append(section_modified_env(measured["6.2.2"], cap))
    if "6.2.3" in measured:
        L.append(section_goal_repositioning(measured["6.2.3"], cap))
    L += [
        "## Differences from the paper",
        "",
        (
            "- The maps are our own designs after the pictures of Figs 10, 13 (the paper gives no map files); the "
            "shortest paths and hence the step counts depend on them."
        ),
        (
            "- The step cap truncates an episode (recorded, never silent); a truncated episode counts with its capped "
            "length in the statistics."
        ),
        (
            "- Q-learning and HAQL session *i* share their seed, so they are step-for-step identical until the heuristic "
            "is first used; the t-test is still the unpaired Student test of the paper."
        ),
        "",
    ]
    Path(path).write_text("\n".join(L))

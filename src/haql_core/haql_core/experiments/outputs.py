"""Figures and numbers of each experiment from its stored sessions (Bianchi et al. (2008), Sec. 6.2).

:func:`make_outputs` writes the tables (:mod:`.analysis`) and figures (:mod:`.figures`) of one experiment
and returns a dict of measured numbers that :mod:`.report` puts next to the paper's claims.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from haql_core import stats
from haql_core.gridworld import GridWorld
from haql_core.heuristic import heuristic_backpropagation

from . import analysis, figures, worlds
from .protocols import ExperimentSpec

SIGNIFICANCE = {"6.2.1": 0.0001, "6.2.2": 0.05, "6.2.3": 0.01}
"""Significance level of each experiment's claim: 0.01 % (Fig 12), 95 % confidence (Fig 16), 99 % (Fig 18)."""


def _world(text: str, name: str) -> GridWorld:
    return GridWorld.from_ascii(text, name=name)


def eps_greedy_optimum(world: GridWorld, epsilon: float = 0.1) -> float:
    """Expected steps from a uniformly random start of the optimal policy executed epsilon-greedily.

    The floor an epsilon-greedy learner cannot beat even with a perfect policy: with probability
    ``1 - epsilon`` the shortest-path action, otherwise a uniformly random one of the four (as in Eq. (10)).
    Solves ``T = 1 + P T`` on the non-goal states (scipy sparse solver).
    """
    from scipy.sparse import csr_matrix, identity
    from scipy.sparse.linalg import spsolve

    pol = heuristic_backpropagation(world, world.goal).policy.astype(np.int64)
    ns = world.next_state
    states = world.start_states.astype(np.int64)
    index = np.full(world.n_states, -1, dtype=np.int64)
    index[states] = np.arange(states.size)
    rows, cols, vals = [], [], []
    for a in range(4):
        p_a = epsilon / 4.0 + (1.0 - epsilon) * (pol[states] == a)
        nxt = index[ns[states, a]]  # -1 for goal states (absorbing, T = 0)
        keep = nxt >= 0
        rows.append(np.arange(states.size)[keep])
        cols.append(nxt[keep])
        vals.append(p_a[keep])
    P = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(states.size,) * 2)
    T = spsolve((identity(states.size, format="csr") - P).tocsc(), np.ones(states.size))
    return float(T.mean())


def _first_all_significant(sig: np.ndarray, start: int) -> int | None:
    """1-based first episode >= start from which every later episode is significant (None if never)."""
    s = sig[start - 1 :]
    if s.size == 0 or not s[-1]:
        return None
    bad = np.flatnonzero(~s)
    return start + (int(bad[-1]) + 1 if bad.size else 0)


def _first_majority(sig: np.ndarray, start: int, window: int = 20) -> int | None:
    """1-based first episode >= start from which every later ``window``-episode window is > 50 % significant."""
    s = sig[start - 1 :].astype(float)
    if s.size < window:
        return None
    frac = np.convolve(s, np.ones(window) / window, mode="valid")  # frac[i]: episodes i..i+window-1
    ok = frac > 0.5
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return start + (int(bad[-1]) + 1 if bad.size else 0)


def _significance(comp: analysis.Comparison, level: float) -> np.ndarray:
    """Episodes where HAQL is significantly better (t > 0: Q-learning needs more steps) at ``level``."""
    return (comp.test.p < level) & (comp.test.t > 0)


def _truncation(groups) -> dict:
    out = {}
    for g in groups:
        for algo, tr in g.truncated.items():
            out[f"{g.name}/{algo}"] = {
                "episodes": int(tr.sum()),
                "sessions": int(tr.any(axis=1).sum()),
                "of": int(tr.shape[0]),
            }
    return out


def make_outputs(spec: ExperimentSpec, data: dict, directory: Path) -> dict:
    """Tables, figures and measured numbers of one experiment."""
    directory = Path(directory)
    groups, comps = analysis.write_tables(spec, data, directory)
    if spec.name == "6.2.1":
        return _unknown_env(spec, data, groups, comps, directory)
    if spec.name == "6.2.2":
        return _modified_env(spec, data, groups, comps, directory)
    if spec.name == "6.2.3":
        return _goal_repositioning(spec, data, groups, comps, directory)
    return {"groups": groups, "comparisons": comps}


def _unknown_env(spec, data, groups, comps, d: Path) -> dict:
    acc = spec.configs[0].protocol.heuristic_after + 1
    n_ep = spec.configs[0].protocol.episodes
    ws = [_world(c.protocol.world, c.name) for c in spec.configs]
    figures.fig_maps(
        ws,
        [f"{c.label} ({c.name})" for c in spec.configs],
        d / "fig10_maps.png",
        suptitle="Sec. 6.2.1 / Fig 10: room configurations (55 x 55), goal (red) upper left",
    )
    allg = groups[0]
    comp = comps[0]
    n = allg.steps["q"].shape[0]
    figures.fig_learning(
        allg.steps["q"],
        allg.steps["haql"],
        d / "fig11_unknown_env.png",
        f"Fig 11: unknown environment, acceleration from episode {acc}\nmean of {n} sessions "
        f"({len(spec.configs)} maps x {spec.sessions}), error bars: 95 % CI of the mean",
        zoom=(1, min(n_ep, 100)),
    )
    level = SIGNIFICANCE["6.2.1"]
    figures.fig_ttest(
        [("|T|, Q-learning vs HAQL", "k", comp.test.t)],
        comp.test.df,
        d / "fig12_ttest_unknown_env.png",
        f"Fig 12: unknown environment, |T| per episode, {n} + {n} sessions\n{stats.T_TEST_NAME}",
        logx=True,
    )
    sig = _significance(comp, level)
    opt = np.array([w.mean_shortest_path() for w in ws])
    per_cfg = []
    for c, w, o, comp_c in zip(spec.configs, ws, opt, comps[1:]):
        q, h = data[c.name]["q"]["steps"], data[c.name]["haql"]["steps"]
        s = _significance(comp_c, level)
        per_cfg.append(
            {
                "config": c.name,
                "optimum": float(o),
                "eps_optimum": eps_greedy_optimum(w, c.params["epsilon"]),
                "haql_after": float(h[:, acc - 1 :].mean()),
                "haql_last": float(h[:, -max(1, n_ep // 10) :].mean()),
                "q_last": float(q[:, -max(1, n_ep // 10) :].mean()),
                "sig_frac": float(s[acc - 1 :].mean()),
            }
        )
    q, h = allg.steps["q"], allg.steps["haql"]
    tail = max(1, n_ep // 10)
    return {
        "acc": acc,
        "episodes": n_ep,
        "n": n,
        "df": comp.test.df,
        "level": level,
        "bound": stats.significance_bound(level, comp.test.df),
        "optimum": float(opt.mean()),
        "eps_optimum": float(np.mean([r["eps_optimum"] for r in per_cfg])),
        "haql_acc_ep": float(h[:, acc - 1].mean()),
        "haql_after": float(h[:, acc - 1 :].mean()),
        "haql_last": float(h[:, -tail:].mean()),
        "q_acc_ep": float(q[:, acc - 1].mean()),
        "q_100": float(q[:, min(n_ep, 100) - 1].mean()),
        "q_last": float(q[:, -tail:].mean()),
        "tail": tail,
        "pre_identical": bool(np.array_equal(q[:, : acc - 1], h[:, : acc - 1])),
        "sig_frac": float(sig[acc - 1 :].mean()),
        "sig_first_all": _first_all_significant(sig, acc),
        "nonsig_after_acc": [int(e) + 1 for e in np.flatnonzero(~sig) if e + 1 >= acc][:20],
        "per_config": per_cfg,
        "truncation": _truncation(groups),
    }


def _modified_env(spec, data, groups, comps, d: Path) -> dict:
    cfg = spec.configs[0]
    proto = cfg.protocol
    acc = proto.heuristic_after + 1
    n_ep = proto.episodes
    w_open = _world(proto.world, "modified_env_open")
    w_closed = _world(proto.changed_world, "modified_env_closed")
    figures.fig_maps(
        [w_open, w_closed],
        [f"(a) episodes 1-{acc - 1}", f"(b) from episode {acc} on"],
        d / "fig13_modified_env_maps.png",
        ncols=2,
        suptitle=f"Sec. 6.2.2 / Fig 13: the right hallway is closed at the start of episode {acc}",
    )
    pols = data[cfg.name]["haql"]["heuristic_policy"]
    optimal = heuristic_backpropagation(w_closed, w_closed.goal)
    wrong0 = worlds.heuristic_mismatch(w_open, w_closed, pols[0]).wrong if len(pols) else None
    figures.fig_policies(
        [
            (
                w_open,
                pols[0],
                f"(a) heuristic after episode {acc - 1} (session 0); orange: not optimal after the change "
                f"({int(wrong0.sum())} states)",
                wrong0,
            ),
            (w_closed, optimal.policy, "(b) optimal policy for the modified environment"),
        ],
        d / "fig14_heuristic_vs_optimal.png",
    )
    q, h = groups[0].steps["q"], groups[0].steps["haql"]
    n = q.shape[0]
    comp = comps[0]
    figures.fig_learning(
        q,
        h,
        d / "fig15_modified_env.png",
        f"Fig 15: modified environment, acceleration from episode {acc}\nmean of {n} sessions, "
        "error bars: 95 % CI of the mean",
        zoom=(1, min(n_ep, 200)),
    )
    figures.fig_ttest(
        [("|T|, Q-learning vs HAQL", "k", comp.test.t)],
        comp.test.df,
        d / "fig16_ttest_modified_env.png",
        f"Fig 16: modified environment, |T| per episode, {n} + {n} sessions\n{stats.T_TEST_NAME}",
    )
    level = SIGNIFICANCE["6.2.2"]
    sig = _significance(comp, level)
    # How wrong the extracted heuristic is on the modified map (Fig 14): per session, the start states whose
    # heuristic action is not a shortest-path action of the closed map.
    r_all, c_all = np.divmod(np.arange(w_closed.n_states), w_closed.cols)
    lower_right = (r_all > w_closed.rows // 2) & (c_all > w_closed.cols // 2)  # the lower-right quadrant
    wrong_n, wrong_frac, wrong_lr = [], [], []
    for pol in pols:
        mm = worlds.heuristic_mismatch(w_open, w_closed, pol)
        wrong_n.append(int(mm.wrong.sum()))
        wrong_frac.append(mm.wrong_fraction)
        wrong_lr.append(float((mm.wrong & lower_right).sum()) / max(int(mm.wrong.sum()), 1))
    design = worlds.heuristic_mismatch(w_open, w_closed)
    first = min(60, n_ep)
    after = np.arange(n_ep) >= acc - 1
    nonsig = [int(e) + 1 for e in np.flatnonzero(~sig & after)]
    return {
        "acc": acc,
        "episodes": n_ep,
        "n": n,
        "df": comp.test.df,
        "level": level,
        "haql_before": float(h[:, acc - 2].mean()),
        "q_before": float(q[:, acc - 2].mean()),
        "haql_acc_ep": float(h[:, acc - 1].mean()),
        "haql_acc_ep_max": int(h[:, acc - 1].max()),
        "haql_acc_ep_long": int((h[:, acc - 1] > 10 * w_closed.mean_shortest_path()).sum()),
        "q_acc_ep": float(q[:, acc - 1].mean()),
        "p_acc_ep": float(comp.test.p[acc - 1]),
        "haql_to60": float(h[:, acc - 1 : first - 1].mean()) if first > acc else float("nan"),
        "q_to60": float(q[:, acc - 1 : first - 1].mean()) if first > acc else float("nan"),
        "haql_after": float(h[:, acc - 1 :].mean()),
        "optimum": w_closed.mean_shortest_path(),
        "optimum_open": w_open.mean_shortest_path(),
        "eps_optimum": eps_greedy_optimum(w_closed, cfg.params["epsilon"]),
        "q_last": float(q[:, -max(1, n_ep // 10) :].mean()),
        "haql_last": float(h[:, -max(1, n_ep // 10) :].mean()),
        "haql_last_median": float(np.median(h[:, -max(1, n_ep // 10) :])),
        "sig_frac_before60": float(sig[acc - 1 : first - 1].mean()) if first > acc else float("nan"),
        "sig_frac_from60": float(sig[first - 1 :].mean()),
        "sig_first_majority": _first_majority(sig, acc),
        "sig_first_all": _first_all_significant(sig, acc),
        "nonsig_after_acc": nonsig[:20],
        "nonsig_after_acc_count": len(nonsig),
        "heuristic_agreement": 1.0 - float(np.mean(wrong_frac)) if wrong_frac else float("nan"),
        "heuristic_wrong_fraction": float(np.mean(wrong_frac)) if wrong_frac else float("nan"),
        "heuristic_wrong_states": float(np.mean(wrong_n)) if wrong_n else float("nan"),
        "heuristic_wrong_lower_right": float(np.mean(wrong_lr)) if wrong_lr else float("nan"),
        "design_wrong_fraction": design.wrong_fraction,
        "design_wrong_states": int(design.wrong.sum()),
        "design_longer_fraction": design.longer_fraction,
        "design_states": design.states,
        "truncation": _truncation(groups),
    }


def _goal_repositioning(spec, data, groups, comps, d: Path) -> dict:
    base = spec.configs[0]
    proto = base.protocol
    move = proto.change_at
    n_ep = proto.episodes
    w_before = _world(proto.world, "before")
    w_after = _world(proto.changed_world, "after")
    by = {g.name: g for g in groups}
    q, h = by[base.name].steps["q"], by[base.name].steps["haql"]
    n = q.shape[0]
    comp = {c.name: c for c in comps}
    figures.fig_learning(
        q,
        h,
        d / "fig17_goal_repositioning.png",
        f"Fig 17: goal moved at the start of episode {move}\nmean of {n} sessions, error bars: 95 % CI of the mean",
        zoom=(max(1, move - 20), min(n_ep, move + 200)),
    )
    figures.fig_ttest(
        [("|T|, Q-learning vs HAQL", "k", comp[base.name].test.t)],
        comp[base.name].test.df,
        d / "fig18_ttest_goal_repositioning.png",
        f"Fig 18: goal repositioning, |T| per episode, {n} + {n} sessions\n{stats.T_TEST_NAME}",
        logx=True,
    )
    variants = [c for c in spec.configs[1:]]
    if variants:
        extra = [
            (c.label, figures.VARIANT_COLORS[(k + 1) % len(figures.VARIANT_COLORS)], by[c.name].steps["haql"])
            for k, c in enumerate(variants)
        ]
        figures.fig_learning(
            q[:, move - 1 :],
            h[:, move - 1 :],
            d / "fig17_goal_repositioning_variants.png",
            f"Sec. 6.2.3 HAQL variants, {n} sessions each: episodes {move}-{n_ep} (x = episode - {move - 1})\n"
            "error bars: 95 % CI of the mean",
            extra=[(lb, col, x[:, move - 1 :]) for lb, col, x in extra],
        )
        tcurves = [(base.label, figures.COLORS["haql"], comp[base.name].test.t[move:])]
        tcurves += [(c.label, col, comp[c.name].test.t[move:]) for c, (_, col, _) in zip(variants, extra)]
        figures.fig_ttest(
            tcurves,
            comp[base.name].test.df,
            d / "fig18_ttest_goal_repositioning_variants.png",
            f"|T| of Q-learning vs each HAQL variant from episode {move + 1} (x = episode - {move})\n"
            f"{stats.T_TEST_NAME}",
            logx=True,
        )
    pol = data[base.name]["haql"]["heuristic_policy"]
    figures.fig_policies(
        [
            (w_before, np.full(w_before.n_states, -1, np.int8), f"episodes 1-{move - 1}: goal upper right"),
            (w_after, pol[0], f"heuristic rebuilt after episode {move} (session 0)"),
        ],
        d / "fig_goal_repositioning_heuristic.png",
    )
    level = SIGNIFICANCE["6.2.3"]
    opt = w_after.mean_shortest_path()
    # Does the rebuilt heuristic lead every start cell to the new goal?
    ns = w_after.next_state
    reach = []
    for p in pol:
        s = w_after.start_states.astype(np.int64)
        for _ in range(w_after.n_states):
            a = p[s]
            s = np.where(a >= 0, ns[s, np.maximum(a, 0)], s)
        reach.append(float(w_after.is_goal[s].mean()))
    rows = []
    for c in spec.configs:
        hh = by[c.name].steps["haql"]
        tr = by[c.name].truncated["haql"][:, move:]
        sig = _significance(comp[c.name], level)
        rows.append(
            {
                "config": c.name,
                "label": c.label,
                "ep_move_mean": float(hh[:, move - 1].mean()),
                "after_mean": float(hh[:, move:].mean()),
                "after_median_session": float(np.median(hh[:, move:].mean(axis=1))),
                "last_mean": float(hh[:, -max(1, (n_ep - move) // 10) :].mean()),
                "max_after": int(hh[:, move:].max()),
                "sessions_long": int((hh[:, move:] > 100 * opt).any(axis=1).sum()),
                "long_sessions_move_steps": [int(x) for x in hh[(hh[:, move:] > 100 * opt).any(axis=1), move - 1]],
                "trunc_episodes": int(tr.sum()),
                "trunc_sessions": int(tr.any(axis=1).sum()),
                "sig_frac": float(sig[move:].mean()),
                "sig_windows": [
                    (a + 1, min(b, n_ep), float(sig[a:b].mean()))
                    for a, b in ((move, move + 100), (move + 100, move + 1000), (move + 1000, n_ep))
                    if a < min(b, n_ep)
                ],
                "sig_first_all": _first_all_significant(sig, move + 1),
            }
        )
    return {
        "move": move,
        "episodes": n_ep,
        "n": n,
        "level": level,
        "optimum_after": opt,
        "eps_optimum_after": eps_greedy_optimum(w_after, base.params["epsilon"]),
        "optimum_before": w_before.mean_shortest_path(),
        "pre_identical": bool(np.array_equal(q[:, : move - 1], h[:, : move - 1])),
        "q_before": float(q[:, move - 101 : move - 1].mean()) if move > 101 else float("nan"),
        "h_before": float(h[:, move - 101 : move - 1].mean()) if move > 101 else float("nan"),
        "q_move": q[:, move - 1].astype(float),
        "h_move": h[:, move - 1].astype(float),
        "move_truncated": int(
            by[base.name].truncated["q"][:, move - 1].sum() + by[base.name].truncated["haql"][:, move - 1].sum()
        ),
        "q_after_first100": float(q[:, move : move + 100].mean()),
        "q_last": float(q[:, -max(1, (n_ep - move) // 10) :].mean()),
        "heuristic_reach": float(np.mean(reach)),
        "rows": rows,
        "truncation": _truncation(groups),
    }

"""Benchmark of the compiled kernels (``haql-grid bench``): env-steps/s on one core, after warm-up.

Q-learning and SARSA are measured from the first episode on (long exploratory episodes); HAQL and HA-SARSA
after 9 exploration episodes and the heuristic build of Sec. 6.2.1 (short, accelerated episodes). The pure-Python
reference (:mod:`haql_core.agents`) is measured briefly as the baseline. Rates are given per wall-clock second
and per CPU second of this process (``time.process_time``); on a busy machine the latter is the fairer
"one core" figure, on an idle one both agree.
"""

from __future__ import annotations

import time

import numpy as np

from .agents import StepwiseGridRunner, TabularAgent
from .gridworld import GridWorld
from .session import GridSession, LearnerParams

__all__ = ["run_benchmark"]


def _measure(world: GridWorld, algo: str, seconds: float, seed: int) -> dict:
    params = LearnerParams()
    sess = GridSession(world, algo, params, seed)
    if sess.uses_heuristic:
        sess.run_episodes(9)
        sess.build_heuristic()
    steps0, t_total, cpu_total, n = sess.env_steps, 0.0, 0.0, 1
    while t_total < seconds:
        t0, c0 = time.perf_counter(), time.process_time()
        sess.run_episodes(n)
        t_total += time.perf_counter() - t0
        cpu_total += time.process_time() - c0
        n = min(n * 2, 1 << 20)
    return {**_rates(sess.env_steps - steps0, t_total, cpu_total), "episodes": sess.episodes}


def _measure_reference(world: GridWorld, seconds: float, seed: int) -> dict:
    agent = TabularAgent(world.n_states, "q", LearnerParams(), seed)
    runner = StepwiseGridRunner(world, agent)
    steps, t0, c0 = 0, time.perf_counter(), time.process_time()
    runner.start_episode()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            t = runner.step()
            steps += 1
            if t.terminal or t.truncated:
                runner.start_episode()
    return _rates(steps, time.perf_counter() - t0, time.process_time() - c0)


def _rates(steps: int, seconds: float, cpu_seconds: float) -> dict:
    """Env-steps, wall and CPU seconds, and the two rates of one measurement."""
    return {
        "env_steps": steps,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "steps_per_second": steps / seconds,
        "steps_per_cpu_second": steps / max(cpu_seconds, 1e-9),
    }


def run_benchmark(world: GridWorld, seconds: float = 1.0, seed: int = 0) -> dict:
    """Env-steps/s of each kernel (warm-up first, so JIT/cache loading is excluded)."""
    warm = GridSession(world, "haql", LearnerParams(), seed)
    warm.run_episodes(1)
    warm.build_heuristic()
    warm.run_episodes(1)
    GridSession(world, "hasarsa", LearnerParams(), seed).run_episodes(1)
    out = {"world": repr(world), "numpy": np.__version__}
    for algo in ("q", "haql", "sarsa", "hasarsa"):
        out[algo] = _measure(world, algo, seconds, seed)
    out["python_reference_q"] = _measure_reference(world, min(seconds, 1.0), seed)
    try:
        import numba

        out["numba"] = numba.__version__
    except ImportError:  # pragma: no cover
        pass
    return out

"""The progress bar of ``haql-launch`` and ``haql-main`` (tqdm, on stderr only when it is a terminal).

It shows the sessions and episodes done, the current episode's steps, actions/s and an ETA; it is quiet in logs,
CI and tests.

The launcher feeds it the learner node's progress line (``progress_file``: ``episode step episodes_done
actions``). The ETA is tqdm's, from the episodes done so far: episodes differ in length by orders of magnitude
(a capped Q-learning episode against a 40-step HAQL one), so it is a rough guide.
"""

from __future__ import annotations

import sys
import time

__all__ = ["RunProgress"]


class RunProgress:
    """One bar over every episode of the run, updated from the learner's progress lines."""

    def __init__(self, sessions: int, episodes: int, enabled: bool = True, stream=None):
        """``sessions`` x ``episodes`` episodes in all; drawn only when ``enabled`` and ``stream`` is a terminal."""
        self.stream = stream or sys.stderr
        self.sessions, self.episodes = sessions, episodes
        self.enabled = bool(enabled) and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = None
        self.sessions_done = 0
        self.label = ""
        self._t0 = time.monotonic()
        self._actions_before = 0
        self._actions = 0
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=sessions * episodes,
                unit="ep",
                desc="episodes",
                file=self.stream,
                dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} episodes [{elapsed}<{remaining}{postfix}]",
            )

    def start_session(self, label: str) -> None:
        """A session (``label``, e.g. ``haql 0``) starts."""
        self.label = label
        self._actions = 0

    def update(self, progress) -> None:
        """The learner's ``(episode, step, episodes_done, actions)`` (None: nothing yet)."""
        if self.bar is None or progress is None:
            return
        episode, step, done, actions = progress
        self._actions = actions
        total = self._actions_before + actions
        rate = total / max(time.monotonic() - self._t0, 1e-9)
        self.bar.n = self.sessions_done * self.episodes + done
        self.bar.set_postfix_str(
            f"session {self.sessions_done + 1}/{self.sessions} ({self.label}), episode "
            f"{episode}: {step} steps, {rate:.0f} actions/s",
            refresh=False,
        )
        self.bar.refresh()

    def update_many(self, progress, in_flight: int) -> None:
        """Multi-robot runs: the learner's ``(episode, step, episodes_done, actions, runs_done)`` over all sessions."""
        if self.bar is None or progress is None or len(progress) < 5:
            return
        _, _, done, actions, runs_done = progress
        rate = actions / max(time.monotonic() - self._t0, 1e-9)
        self.bar.n = done
        self.bar.set_postfix_str(
            f"{runs_done}/{self.sessions} sessions done, {in_flight} in flight, {rate:.0f} actions/s", refresh=False
        )
        self.bar.refresh()

    def end_session(self) -> None:
        """The current session finished."""
        self.sessions_done += 1
        self._actions_before += self._actions
        self._actions = 0
        if self.bar is not None:
            self.bar.n = self.sessions_done * self.episodes
            self.bar.refresh()

    def write(self, line: str) -> None:
        """Print a line above the bar (stdout without a bar)."""
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

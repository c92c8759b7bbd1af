"""The progress callback of :mod:`haql_core.sweep` (imports Ray Tune; only a sweep imports this module).

A module-level class so that Tune, which pickles its callbacks into the experiment state, restores it by
reference on resume and the restored callback reports to this process's bar (:data:`PROGRESS`).
"""

from __future__ import annotations

from ray import tune

PROGRESS: dict = {}
"""The running sweep's tqdm bar (``bar``), trials finished in this process (``now``) and failed (``failed``)."""


class Progress(tune.Callback):
    """tqdm bar of trials done and failed, with ETA (quiet when stderr is not a terminal)."""

    def __getstate__(self):
        return {}

    def _bump(self, failed: bool) -> None:
        PROGRESS["now"] = PROGRESS.get("now", 0) + 1
        if failed:
            PROGRESS["failed"] = PROGRESS.get("failed", 0) + 1
        bar = PROGRESS.get("bar")
        if bar is not None:
            bar.set_postfix_str(f"{PROGRESS.get('failed', 0)} failed")
            bar.update()

    def on_trial_complete(self, iteration, trials, trial, **info):
        """A trial finished."""
        self._bump(False)

    def on_trial_error(self, iteration, trials, trial, **info):
        """A trial failed (after its retry)."""
        self._bump(True)

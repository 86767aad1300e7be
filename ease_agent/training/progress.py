"""The training progress bar: steps per second, losses, epsilon and episode scores (tqdm)."""

from __future__ import annotations

import logging

from tqdm import tqdm

from ease_agent.training.trainer import Progress

log = logging.getLogger(__name__)


class ProgressBar:
    def __init__(self, total: int, initial: int = 0, enabled: bool = True, every: int = 25) -> None:
        self.enabled, self.every = enabled, every
        self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, disable=not enabled)
        self._shown = initial

    def update(self, progress: Progress, metrics: dict[str, float]) -> None:
        if progress.step - self._shown < self.every and progress.step != self.bar.total:
            return
        self.bar.update(progress.step - self._shown)
        self._shown = progress.step
        fields = {"eps": f"{metrics['epsilon']:.2f}", "L_E": f"{metrics['error']:.0f}"}
        if progress.last_update is not None:
            fields["td"] = f"{progress.last_update.loss:.4f}"
            fields["Q"] = f"{progress.last_update.mean_q:.2f}"
        recent = progress.recent_ar()
        if recent is not None:
            fields["AR10"] = f"{recent:.1f}"
            fields["episodes"] = str(len(progress.episode_scores))
        self.bar.set_postfix(fields, refresh=False)
        if not self.enabled and progress.step % 1000 == 0:
            log.info("step %d: %s", progress.step, fields)

    def close(self) -> None:
        self.bar.close()

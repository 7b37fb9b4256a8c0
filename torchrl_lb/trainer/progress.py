"""Progress of a run: tqdm's bar, or, when several runs share the terminal (a Hydra sweep whose launcher runs jobs
in parallel), one plain line per tenth of the run, which cannot interleave with another job's output."""

from __future__ import annotations

from tqdm import tqdm

__all__ = ["ProgressLines", "make_progress", "parallel_jobs"]


def parallel_jobs() -> int:
    """How many jobs of this Hydra sweep run at once (the launcher's ``n_jobs``); 1 outside a sweep."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return 1
    hydra_cfg = HydraConfig.get()
    if hydra_cfg.mode != RunMode.MULTIRUN:
        return 1
    return int(hydra_cfg.launcher.get("n_jobs", 1) or 1)


class ProgressLines:
    """tqdm's ``update`` / ``set_postfix`` / ``close``, printed as one line each time the run passes another
    ``1 / lines`` of ``total`` (and at the end): ``<desc>: 40% (20000/50000 frames) eval/return=412``."""

    def __init__(self, total: int, initial: int = 0, desc: str = "", lines: int = 10) -> None:
        self.total, self.count, self.desc, self.lines = total, initial, desc, lines
        self.postfix: dict = {}
        self._printed = self._tenth(initial)

    def _tenth(self, count: int) -> int:
        return min(self.lines, count * self.lines // max(self.total, 1))

    def update(self, frames: int) -> None:
        self.count += frames
        tenth = self._tenth(self.count)
        if tenth > self._printed:
            self._printed = tenth
            self._print()

    def set_postfix(self, postfix: dict) -> None:
        self.postfix = dict(postfix)

    def _print(self) -> None:
        extra = " ".join(f"{key}={value}" for key, value in self.postfix.items())
        print(
            f"{self.desc}: {self.count / max(self.total, 1):.0%} ({self.count}/{self.total} frames) {extra}".rstrip(),
            flush=True,
        )

    def close(self) -> None:
        if self._printed < self.lines:
            self._print()


def make_progress(total: int, initial: int, desc: str, enabled: bool, jobs: int | None = None):
    """A tqdm bar for one run at a time; :class:`ProgressLines` when ``jobs`` (default: :func:`parallel_jobs`)
    run at once; a disabled bar when ``enabled`` is false."""
    jobs = parallel_jobs() if jobs is None else jobs
    if enabled and jobs > 1:
        return ProgressLines(total, initial, desc)
    return tqdm(total=total, initial=initial, disable=not enabled, desc=desc)

"""The commands' progress bar: :class:`rich.progress.Progress`, silent when disabled."""

from __future__ import annotations

from rich.progress import Progress


class ProgressBar(Progress):
    """:class:`rich.progress.Progress` that writes nothing at all when ``disable=True``.

    rich before 14.1 printed a blank line on stop for a console that is not a terminal
    even with the bar disabled, so a command's log (``2> log``) began with an empty
    line with the oldest rich the project allows (13.x); newer rich does not. Every
    rich prints that line when a bar that never started is stopped (a sweep refused
    before its first run began its error with an empty line on a piped stderr).
    """

    def stop(self) -> None:
        """Stop the display; nothing is written when the bar is disabled or was never
        started."""
        if not self.disable and self.live.is_started:
            super().stop()

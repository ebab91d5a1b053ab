"""Progress on stderr for the command line: a live bar on a terminal, a few plain lines in a log.

:class:`ProgressBar` is a ``progress(fraction, message)`` callback (what
:func:`engine.placement.trace` calls between batches of lines) with ``close()``:

- stderr is a terminal: a tqdm bar redrawn in place, shown once the run has lasted ``delay``
  seconds (short runs print nothing);
- stderr is not a terminal (a log file, a pipe): one plain line such as
  ``trace: 40% (saturation, 12,345 lines)``, the first at the first update after ``delay``
  seconds, then at most one every ``interval`` seconds (a long run writes a handful of lines,
  not thousands of carriage returns). ``close()`` adds nothing: the command's own summary line
  follows.
"""

import re
import sys
import time

_LINES = re.compile(r"^(?P<phase>[^:]+): (?P<n>\d+) lines$")


def plain_message(message):
    """ "saturation: 12345 lines" -> "saturation, 12,345 lines"; other messages unchanged."""
    m = _LINES.match(message)
    if m is None:
        return message
    return f"{m.group('phase')}, {int(m.group('n')):,} lines"


class ProgressBar:
    """``progress(fraction, message)`` for the CLI, on ``stream`` (default stderr).

    ``label``: what is running ("trace"); ``delay``: seconds before the first report (default
    1); ``interval``: seconds between two plain lines when ``stream`` is not a terminal (default
    5); ``tty``: force terminal (True) or log (False) mode, default ``stream.isatty()``.
    """

    def __init__(self, label="trace", stream=None, delay=1.0, interval=5.0, tty=None, clock=time.monotonic):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.delay = float(delay)
        self.interval = float(interval)
        self.clock = clock
        self.t0 = clock()
        self.bar = None
        self.last = None  # time of the last plain line
        if tty is None:
            try:
                tty = bool(self.stream.isatty())
            except (AttributeError, ValueError, OSError):
                tty = False
        self.tty = tty

    def __call__(self, fraction, message):
        now = self.clock()
        if now - self.t0 < self.delay:
            return
        pct = int(100 * min(max(float(fraction), 0.0), 1.0))
        if self.tty:
            self._bar(pct, message)
        elif self.last is None or now - self.last >= self.interval:
            self.last = now
            try:
                self.stream.write(f"{self.label}: {pct}% ({plain_message(message)})\n")
                self.stream.flush()
            except (OSError, ValueError):
                pass

    def _bar(self, pct, message):
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=100,
                unit="%",
                desc=self.label,
                leave=False,
                file=self.stream,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix} [{elapsed}]",
            )
        self.bar.n = pct
        self.bar.set_postfix_str(message, refresh=False)
        self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None

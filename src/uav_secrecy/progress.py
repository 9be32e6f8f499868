"""One progress reporter for long commands (``sweep``, ``reproduce``).

* stderr is a terminal: a rich bar (done/total, rate, elapsed, ETA, the last item's label);
* stderr is not a terminal (CI, ``nohup``, a log file, a pipe): plain lines such as
  ``sweep: 12/40 cases, 0.40 cases/s, 30 s elapsed, ETA 70 s``, at most one every
  ``interval_s`` seconds (default 5 s, environment variable ``UAV_SECRECY_PROGRESS_INTERVAL``)
  while work finishes, a heartbeat line after ``heartbeat_s`` (default 6 intervals) when nothing
  finished, and a final line at the end (``..., done in 33 s`` or ``..., stopped after 33 s``);
* disabled (``--json``, ``--no-progress``): nothing at all.

The ETA comes from the rate of finished items, or, when the caller says how much work each item is
(``advance(..., work=(done, total))`` in any unit, e.g. predicted seconds), from the rate of finished work:
items of very different cost (a certified bound against a static solve) then give an ETA that does not
swing with the order they finish in. :meth:`ProgressReporter.start_phase` ends one phase (its final line)
and starts the next under a new label and unit (``reproduce``: the cases, then the figures).

Use it as a context manager; the object it returns is called as ``advance(done, total, label)``:

>>> import io
>>> buf = io.StringIO()
>>> with ProgressReporter("demo", stream=buf, terminal=False) as advance:
...     advance(1, 2, "first")
...     advance(2, 2, "second")
>>> buf.getvalue().splitlines()[-1].startswith("demo: 2/2 cases")
True
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Callable, TextIO

__all__ = ["DEFAULT_INTERVAL_S", "ProgressReporter", "format_duration", "plain_line"]

DEFAULT_INTERVAL_S = 5.0
_ENV_INTERVAL = "UAV_SECRECY_PROGRESS_INTERVAL"


def _interval_from_env(default: float) -> float:
    raw = os.environ.get(_ENV_INTERVAL)
    if not raw:
        return default
    try:
        value = float(raw)
    except ValueError:
        return default
    return value if value > 0 else default


def format_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``2 h 01 min`` (whole seconds)."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def _format_rate(rate: float | None, unit: str) -> str:
    if not rate:
        return f"-- {unit}/s"
    return f"{rate:.2f} {unit}/s" if rate >= 0.1 else f"{60 * rate:.2f} {unit}/min"


def plain_line(label: str, done: int, total: int | None, elapsed_s: float, rate: float | None, *,
               unit: str = "cases", final: str | None = None, eta_s: float | None = None) -> str:
    """One plain progress line: ``label: done/total unit, rate, elapsed[, ETA | final]``; the ETA is ``eta_s``
    when given, else ``(total - done) / rate`` when the rate is known."""
    count = f"{done}/{total}" if total is not None else f"{done}"
    parts = [f"{label}: {count} {unit}", _format_rate(rate, unit)]
    if final is not None:
        parts.append(f"{final} {format_duration(elapsed_s)}")
    else:
        parts.append(f"{format_duration(elapsed_s)} elapsed")
        if eta_s is None and total is not None and rate:
            eta_s = (total - done) / rate
        if total is not None and done < total:
            parts.append("ETA --" if eta_s is None else f"ETA {format_duration(eta_s)}")
    return ", ".join(parts)


class ProgressReporter:
    """Progress of ``total`` items on stderr; see the module docstring.

    Parameters
    ----------
    label : first word of every line / the bar's description (``sweep``, ``reproducing``).
    enabled : False draws nothing (``--json``).
    unit : what is counted (``cases``).
    interval_s : minimum seconds between plain lines [default 5, or $UAV_SECRECY_PROGRESS_INTERVAL].
    heartbeat_s : a plain line after this long without one even when nothing finished [6 intervals].
    stream : where plain lines go [default: ``sys.stderr`` at the time of writing].
    terminal : force the rich bar (True) or plain lines (False) [default: rich's terminal detection].
    clock : monotonic clock (tests).
    rate : show the rate and the ETA [True]; False for a bar whose total is a budget rather than work (a
        certificate stops at its tolerance, usually well before its budget).
    """

    def __init__(self, label: str, enabled: bool = True, *, unit: str = "cases", interval_s: float | None = None,
                 heartbeat_s: float | None = None, stream: TextIO | None = None, terminal: bool | None = None,
                 clock: Callable[[], float] = time.monotonic, rate: bool = True):
        self.label = label
        self.enabled = enabled
        self.unit = unit
        self.interval_s = interval_s if interval_s is not None else _interval_from_env(DEFAULT_INTERVAL_S)
        self.heartbeat_s = heartbeat_s if heartbeat_s is not None else 6 * self.interval_s
        self._stream = stream
        self._terminal = terminal
        self._clock = clock
        self._show_rate = rate
        self._lock = threading.Lock()
        self._progress = None  # rich Progress on a terminal
        self._task = None
        self._plain = False
        self._t0: float | None = None
        self._done = 0
        self._done0: int | None = None  # first count seen (items already done when the run started)
        self._t_first: float | None = None
        self._total: int | None = None
        self._work: tuple[float, float] | None = None  # (done, total) work of this phase, when the caller gives it
        self._printed_done: int | None = None
        self._last_line: float | None = None
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        self.lines: int = 0  # plain lines written (tests, diagnostics)

    # -- context manager ------------------------------------------------------ #
    def __enter__(self) -> "ProgressReporter":
        self._t0 = self._clock()
        if not self.enabled:
            return self
        terminal = self._terminal
        if terminal is None:
            from rich.console import Console

            terminal = Console(stderr=True).is_terminal
        if terminal:
            self._start_rich()
        else:
            self._plain = True
            self._ticker = threading.Thread(target=self._tick, name=f"progress-{self.label}", daemon=True)
            self._ticker.start()
        return self

    def __exit__(self, exc_type, *exc) -> bool:
        if self._progress is not None:
            self._progress.__exit__(exc_type, *exc)
            self._progress = None
        if self._plain:
            self._stop.set()
            if self._ticker is not None:
                self._ticker.join(timeout=5)
            with self._lock:
                if self._total is not None:
                    ok = exc_type is None and self._done >= self._total
                    self._write(self._line(final="done in" if ok else "stopped after"))
        return False

    # -- updates --------------------------------------------------------------- #
    def __call__(self, done: int, total: int | None, label: str = "", *,
                 work: tuple[float, float] | None = None) -> None:
        self.advance(done, total, label, work=work)

    def advance(self, done: int, total: int | None, label: str = "", *,
                work: tuple[float, float] | None = None) -> None:
        """``done`` of ``total`` items finished; ``label`` names the last one (shown on the bar only);
        ``work``: (finished, total) work of this phase in any unit, for the ETA."""
        if not self.enabled:
            return
        now = self._clock()
        with self._lock:
            if self._done0 is None:
                self._done0, self._t_first = done, now
            self._done, self._total = done, total
            if work is not None:
                self._work = (float(work[0]), float(work[1]))
            if self._progress is not None:
                if self._task is None:
                    self._task = self._progress.add_task(self.label, total=total, label="", unit=self.unit)
                self._progress.update(self._task, completed=done, total=total, label=str(label)[:40])
                return
            if self._plain and done != self._printed_done and done > 0 and (
                    self._last_line is None or now - self._last_line >= self.interval_s):
                self._write(self._line())

    def start_phase(self, label: str, unit: str = "steps") -> None:
        """End the current phase (its final line, or its finished bar) and count ``unit`` under ``label``."""
        if not self.enabled:
            return
        with self._lock:
            if self._plain and self._total is not None:
                self._write(self._line(final="done in"))
            self.label, self.unit = label, unit
            self._t0 = self._clock()
            self._done, self._done0, self._t_first, self._total, self._work = 0, None, None, None, None
            self._printed_done = self._last_line = None
            self._task = None  # the rich bar: the next advance adds a new line

    def _eta(self) -> float | None:
        """Seconds left: from the work rate of this phase when known, else from the item rate."""
        if self._work is not None:
            done, total = self._work
            elapsed = self._clock() - (self._t0 if self._t0 is not None else self._clock())
            if done <= 0 or elapsed <= 0:
                return None
            return max(0.0, total - done) * elapsed / done
        rate = self._rate()
        return (self._total - self._done) / rate if rate and self._total is not None else None

    def _eta_text(self) -> str:
        if self._total is None or self._done >= self._total:
            return ""
        eta = self._eta()
        return "ETA --" if eta is None else f"ETA {format_duration(eta)}"

    def _rate(self) -> float | None:
        now = self._clock()
        if self._done0 is None or self._t_first is None:
            return None
        n = self._done - self._done0
        dt = now - self._t_first
        if n <= 0 or dt <= 0:
            return None
        return n / dt

    def _line(self, final: str | None = None) -> str:
        elapsed = self._clock() - (self._t0 if self._t0 is not None else self._clock())
        return plain_line(self.label, self._done, self._total, elapsed, self._rate(), unit=self.unit, final=final,
                          eta_s=self._eta())

    def _write(self, line: str) -> None:
        stream = self._stream if self._stream is not None else sys.stderr
        try:
            if stream is sys.__stderr__ and stream is not None:
                # the real stderr: one os.write, without taking the Python buffer's lock -- a process pool
                # forking while this (ticker) thread held that lock would leave it locked in the workers
                # (stderr is line-buffered: complete lines written by others are already out)
                data = (line + "\n").encode(getattr(stream, "encoding", None) or "utf-8", errors="replace")
                fd = stream.fileno()
                while data:
                    data = data[os.write(fd, data):]
            else:
                stream.write(line + "\n")
                stream.flush()
        except (OSError, ValueError):  # closed pipe / stream: progress is never worth a crash
            return
        self._printed_done = self._done
        self._last_line = self._clock()
        self.lines += 1

    def _tick(self) -> None:
        """Plain mode: a line when work finished since the last one, or a heartbeat when none did."""
        period = min(self.interval_s, 1.0)
        while not self._stop.wait(period):
            now = self._clock()
            with self._lock:
                last = self._last_line if self._last_line is not None else self._t0
                since = now - (last if last is not None else now)
                changed = self._done != self._printed_done and self._done > 0
                if (changed and since >= self.interval_s) or since >= self.heartbeat_s:
                    self._write(self._line())

    # -- rich bar ---------------------------------------------------------------- #
    def _start_rich(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn
        from rich.text import Text

        reporter = self

        class RateColumn(ProgressColumn):
            def render(self, task):  # noqa: D401 - rich API
                return Text(_format_rate(task.finished_speed or task.speed, task.fields["unit"]),
                            style="progress.data.speed")

        class EtaColumn(ProgressColumn):  # the reporter's ETA (work-based when known), for the current phase
            def render(self, task):  # noqa: D401 - rich API
                return Text("" if task.id != reporter._task else reporter._eta_text(), style="progress.remaining")

        console = Console(stderr=True, file=self._stream) if self._stream is not None else Console(stderr=True)
        rate_eta = (RateColumn(), TimeElapsedColumn(), EtaColumn()) if self._show_rate else (TimeElapsedColumn(),)
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), *rate_eta,
                                  TextColumn("{task.fields[label]}"), console=console, transient=False,
                                  speed_estimate_period=120.0)
        self._progress.__enter__()

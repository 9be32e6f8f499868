"""Ctrl-C that is never lost: :func:`catch_interrupts` (the CLI runs every command inside it) and
:func:`checkpoint`.

CPython raises ``KeyboardInterrupt`` wherever the main thread is when SIGINT arrives. Inside a destructor,
a weakref callback or a garbage collection the exception cannot propagate: CPython prints "Exception
ignored in ..." and carries on, so a command could run on for seconds and exit 0 after a Ctrl-C. While
:func:`catch_interrupts` is active:

* SIGINT raises ``KeyboardInterrupt`` as usual, once: a second Ctrl-C while the first one unwinds is ignored,
  so that clean-up code (ending a worker pool, printing what was kept) is not itself interrupted;
* a ``KeyboardInterrupt`` swallowed as "unraisable" is raised again in the main thread a moment later
  (``sys.unraisablehook`` and ``_thread.interrupt_main`` from a timer thread), without the message;
* :func:`checkpoint` raises ``KeyboardInterrupt`` if a Ctrl-C arrived but did not stop the work (code that
  caught and dropped it); long loops call it between steps.

Outside :func:`catch_interrupts` (library use) nothing changes and :func:`checkpoint` does nothing. A
process started with SIGINT ignored (a background job) keeps ignoring it.

Example
-------
>>> with catch_interrupts():
...     checkpoint()          # no Ctrl-C arrived: returns
"""

from __future__ import annotations

import _thread
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Iterator

__all__ = ["catch_interrupts", "checkpoint"]

_RETRY_S = 0.01  # a swallowed Ctrl-C is raised again after this long (s); until it lands, again and again


class _State:
    depth = 0           # nesting of catch_interrupts (only the outermost installs the handlers)
    received = False    # a Ctrl-C arrived while active
    retry = False       # the KeyboardInterrupt was swallowed: raise it once more
    previous_handler = None
    previous_hook = None


_state = _State()


def _on_sigint(signum, frame) -> None:
    if not _state.received or _state.retry:
        _state.received, _state.retry = True, False
        raise KeyboardInterrupt
    # a second Ctrl-C while the first one unwinds: ignored


def _on_unraisable(unraisable) -> None:
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        _state.retry = True
        # from another thread, a moment later: the main thread would handle it inside this hook (and drop it again)
        threading.Timer(_RETRY_S, _thread.interrupt_main).start()
        return
    (_state.previous_hook or sys.__unraisablehook__)(unraisable)


def checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C arrived inside :func:`catch_interrupts` and was dropped."""
    if _state.depth > 0 and _state.received:
        raise KeyboardInterrupt


@contextmanager
def catch_interrupts() -> Iterator[None]:
    """Inside: Ctrl-C is never lost (see the module docstring). Main thread only; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outermost = _state.depth == 0
    if outermost:
        handler = signal.getsignal(signal.SIGINT)
        if handler is not signal.default_int_handler:  # ignored (a background job) or someone else's handler
            yield
            return
        _state.received = _state.retry = False
        _state.previous_handler, _state.previous_hook = handler, sys.unraisablehook
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _on_unraisable
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        if outermost:
            sys.unraisablehook = _state.previous_hook
            signal.signal(signal.SIGINT, _state.previous_handler)

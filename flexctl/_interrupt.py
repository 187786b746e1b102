"""Ctrl-C that a library cannot swallow.

Python turns SIGINT into :class:`KeyboardInterrupt`, and a bare ``except:`` anywhere in a
third-party import or call can catch it and carry on.  The handler installed here also
records the signal, and :func:`check` raises it again at the points where flexctl commits
work (between report stages, before a report folder replaces the previous one, at the end
of a command), so an interrupted run never writes its result and always exits 130.
"""
from __future__ import annotations

import signal
import sys

__all__ = ["install", "check", "received", "clear"]

_received = False
_default_unraisable = sys.unraisablehook


def _handler(signum, frame) -> None:
    global _received
    _received = True
    raise KeyboardInterrupt


def _unraisable(unraisable) -> None:
    """:data:`sys.unraisablehook`: a recorded Ctrl-C raised where Python cannot propagate it (a
    weakref callback, a ``__del__``) is not printed; :func:`check` raises it again."""
    if _received and isinstance(unraisable.exc_value, KeyboardInterrupt):
        return
    _default_unraisable(unraisable)


def install() -> None:
    """Install the recording handler in place of Python's default one (main thread only), and
    the hook that keeps a recorded Ctrl-C out of the "Exception ignored" messages."""
    if sys.unraisablehook is not _unraisable:
        global _default_unraisable
        _default_unraisable = sys.unraisablehook
        sys.unraisablehook = _unraisable
    try:
        if signal.getsignal(signal.SIGINT) in (signal.default_int_handler, _handler):
            signal.signal(signal.SIGINT, _handler)
    except ValueError:                  # not the main thread: signals are not ours to handle
        pass


def received() -> bool:
    """Whether SIGINT arrived since the last :func:`clear`."""
    return _received


def clear() -> None:
    global _received
    _received = False


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if SIGINT arrived, even if it was caught on the way."""
    if _received:
        raise KeyboardInterrupt

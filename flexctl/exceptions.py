"""The one exception module of flexctl.

User errors (design files, CLI arguments) are :class:`DesignError`; the CLI turns
them into one line and exit code 2.  Numerical failures that are not the user's
fault are :class:`FlexctlNumericalError`.
"""
from __future__ import annotations

__all__ = ["FlexctlError", "DesignError", "FlexctlNumericalError", "SynthesisError"]


class FlexctlError(Exception):
    """Base class of every flexctl error."""


class DesignError(FlexctlError, ValueError):
    """Bad user input: names the file, the key, the value and what is allowed.

    Parameters
    ----------
    file : str or None
        The design file (or ``"<cli>"`` for a command-line argument).
    key : str
        Dotted key inside the file, e.g. ``"link1.length"``.
    value : object
        The offending value (``"<missing>"`` when the key is absent).
    allowed : str
        What would have been accepted.
    """

    def __init__(self, file: str | None, key: str, value: object, allowed: str):
        self.file = file if file is not None else "<input>"
        self.key = key
        self.value = value
        self.allowed = allowed
        super().__init__(f"{_one_line(self.file)}: key '{_one_line(key)}': value {value!r}: {allowed}")


def _one_line(text: str) -> str:
    """``text`` as written, with its control characters (a newline in a quoted TOML key) escaped,
    so that the message stays one line."""
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


class FlexctlNumericalError(FlexctlError, ArithmeticError):
    """A computation failed for numerical reasons (divergence, ill-conditioning)."""


class SynthesisError(FlexctlError, RuntimeError):
    """Controller synthesis failed (infeasible, ill-posed); the message says why.  ``file`` is the
    design file whose synthesis failed (:func:`flexctl.pipeline.synthesize` sets it), or None."""

    file: str | None = None

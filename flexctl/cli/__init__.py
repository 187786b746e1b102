"""The ``flexctl`` command line.

Each sub-command lives in its own module ``flexctl.cli.<name>`` that defines
``add_arguments(parser)`` and ``run(args) -> int``.  User errors
(:class:`~flexctl.exceptions.DesignError`, and a design whose synthesis fails,
:class:`~flexctl.exceptions.SynthesisError`) become one line on stderr and exit code 2, never a
traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from ..exceptions import DesignError, SynthesisError

__all__ = ["main", "COMMANDS"]

#: sub-command name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "modes": ("flexctl.cli.modes", "natural frequencies and modes of an arm design"),
    "simulate": ("flexctl.cli.simulate", "open-loop pulse / feed-forward maneuver on the full linear and nonlinear plants"),
    "converge": ("flexctl.cli.converge", "mesh convergence study (paper section III.D)"),
    "reduce": ("flexctl.cli.reduce", "reduce the full plant: modal / balanced truncation with H-inf error bounds"),
    "report": ("flexctl.cli.report", "the main job: design files to design reports (HTML, JSON)"),
    "bench": ("flexctl.cli.bench", "run every benchmarks/bench_*.py and collect their JSON with the machine"),
    "design": ("flexctl.cli.design", "synthesis only: the controller of a design file and its summary"),
    "verify": ("flexctl.cli.verify", "closed-loop verification on the reduced, full linear and nonlinear plants"),
    "sweep": ("flexctl.cli.sweep", "robustness sweep over plant variations on Dask, with report"),
    "export": ("flexctl.cli.export", "export a design: JSON / MATLAB .mat bundles, C99 controller module"),
    "tune": ("flexctl.cli.tune", "tune a design's [tune] keys to meet every requirement on every uncertainty scenario"),
}


class _Version(argparse.Action):
    """``--version``: the installed version, read (importlib.metadata) only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"flexctl {__version__}")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """argparse's parser with one-line errors, reading every argument that starts with ``-`` and a
    digit (``-5,10``, ``-1e-3``, ``-.5``) as a value.

    argparse takes an argument for an option unless it looks like a negative number, which it
    reads as ``-5`` or ``-0.5`` only: ``--band-hz -5,10`` or ``--dt -1e-3`` would be "expected one
    argument" instead of the option's own check of the value.  No option of flexctl starts with a
    digit, so the wider pattern (the one later argparse releases use) takes nothing away.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message: str) -> None:  # one line, exit 2 (argparse's own convention)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The full parser; given ``argv``, only the sub-command it names imports its module.

    A sub-command module is imported for its ``add_arguments`` only when the command line
    needs its options, so ``flexctl --help`` and ``flexctl CMD --help`` load one module at most
    (the heavy libraries are imported inside each ``run``).
    """
    wanted = None if argv is None else next((a for a in argv if not a.startswith("-")), "")
    parser = _Parser(prog="flexctl", description="Control design for flexible-link manipulators.")
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(_module=module)
        if wanted is None or name == wanted:
            importlib.import_module(module).add_arguments(p)
    return parser


def _numpy_without_huge_pages() -> None:
    """In the command's own process: numpy does not advise transparent huge pages, unless the user
    set ``NUMPY_MADVISE_HUGEPAGE`` (numpy's own switch, read when numpy is first imported; the
    local worker processes inherit it, Dask workers that flexctl does not start do not; a kernel
    whose huge pages are ``always`` on gives them regardless).

    numpy advises the kernel to back every array from 4 MiB with huge pages.  The stages
    allocate many short-lived arrays of tens to hundreds of megabytes (frequency grids, time
    series of the full plant), and on virtual machines, where the host backs the guest's memory
    on first touch, faulting in a huge page costs far more system time than its fewer TLB
    misses save (docs/benchmarks.md).  A command run from Python (``main(argv)``) leaves the
    caller's numpy as it is.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``flexctl`` console script; returns the exit code.

    Bad input is one line on stderr and exit 2; Ctrl-C at any moment (argument parsing,
    imports, a stage, the cleanup of a Dask cluster) is ``flexctl CMD: interrupted`` and exit
    130, after every ``finally`` block has removed what the run had half-written.

    ``argv``: the command's arguments; None reads this process's own command line, as the console
    script does.  A call with ``argv`` (a command run from Python) gives the caller back its own
    Ctrl-C handler when it returns; the process's own command ignores a second Ctrl-C after an
    interruption, while it exits.
    """
    import signal

    from .. import _interrupt

    own_process = argv is None
    if own_process:
        _numpy_without_huge_pages()
    try:
        caller_handler = signal.getsignal(signal.SIGINT)
    except ValueError:                  # pragma: no cover - not the main thread
        caller_handler = None
    _interrupt.install()
    _interrupt.clear()
    command = "flexctl"
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        command = next((f"flexctl {a}" for a in argv if a in COMMANDS), "flexctl")
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        code = int(importlib.import_module(args._module).run(args))
        _interrupt.check()              # a Ctrl-C some library caught on the way
        return code
    except KeyboardInterrupt:
        return _interrupted(command, own_process)
    except Exception as exc:
        if _interrupt.received():       # raised because of the Ctrl-C (e.g. an import it broke off)
            return _interrupted(command, own_process)
        if isinstance(exc, DesignError):
            print(f"{command}: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, SynthesisError):     # a design without a controller: bad input too
            where = f"{exc.file}: " if exc.file else ""
            print(f"{command}: error: {where}synthesis failed: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, BrokenPipeError):    # output piped into a reader that quit (``| head``)
            _quiet_stdout()
            return 1
        raise
    finally:                            # the record of a Ctrl-C belongs to this command only
        _interrupt.clear()
        if not own_process and caller_handler is not None:
            try:
                signal.signal(signal.SIGINT, caller_handler)
            except ValueError:          # pragma: no cover - not the main thread
                pass


def _interrupted(command: str, own_process: bool) -> int:
    import signal

    if own_process:                     # a second Ctrl-C while the process exits: no traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        print(f"{command}: interrupted", file=sys.stderr, flush=True)
    except OSError:
        pass
    return 130


def _quiet_stdout() -> None:
    import os

    try:                                # Python flushes stdout at exit: point it at /dev/null
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

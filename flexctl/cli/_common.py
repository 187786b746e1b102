"""Argument helpers shared by the sub-commands."""
from __future__ import annotations

import argparse
from pathlib import Path

from .._json import dump_json  # noqa: F401  (the commands' JSON output)
from ..exceptions import DesignError

DEFAULT_ARM = "designs/seed_arm.toml"


#: what the file argument of a command may be: its metavar and its help
_FILE_ARGUMENTS = {
    "arm": ("ARM", "arm file (TOML)"),
    "arm or design": ("ARM|DESIGN", "arm file, or a controller design: its arm (design.plant) and its [reduction] "
                                    "as the defaults (TOML)"),
    "design": ("DESIGN", "controller design file (TOML)"),
    "any": ("FILE", "arm file, controller design or sweep file (TOML)"),
}


def add_design_argument(p: argparse.ArgumentParser, default: str | None = DEFAULT_ARM, takes: str = "arm") -> None:
    """The command's file argument (``args.design``): ``takes`` one of :data:`_FILE_ARGUMENTS`
    (the kinds of file its ``run`` reads); optional with ``default``."""
    metavar, what = _FILE_ARGUMENTS[takes]
    if default is None:
        p.add_argument("design", metavar=metavar, help=what)
    else:
        p.add_argument("design", metavar=metavar, nargs="?", default=default, help=f"{what}, default {default}")


def whole_number_in(low: int, high: int | None = None, why: str = ""):
    """An argparse type: a whole number in ``[low, high]``, or ``>= low`` without ``high``; ``why``
    says where ``high`` comes from (one clear message otherwise)."""
    allowed = f"whole number >= {low}" if high is None else f"whole number in [{low}, {high}]"
    message = f"must be a {allowed}" + (f" ({why})" if why else "")

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < low or (high is not None and v > high):
            raise argparse.ArgumentTypeError(f"{text!r}: {message}")
        return v
    parse.__name__ = allowed
    return parse


positive_int = whole_number_in(1)


#: worker processes per usable CPU at most (``--workers``): more only queue on the cores, each
#: holding its own copy of the models
WORKERS_PER_CPU = 4


def worker_processes(low: int):
    """An argparse type: a number of local worker processes, a whole number from ``low`` to
    :data:`WORKERS_PER_CPU` per usable CPU."""
    def parse(text: str) -> int:
        from .._validate import usable_cpus

        cpus = usable_cpus()
        return whole_number_in(low, WORKERS_PER_CPU * cpus, f"at most {WORKERS_PER_CPU} worker processes per usable "
                               f"CPU; this machine has {cpus}")(text)
    parse.__name__ = f"number of worker processes >= {low}"
    return parse


def elements_per_link(text: str) -> int:
    """An argparse type: FE elements per link, a whole number >= 1 within the FE size budget."""
    from ..params import check_fe_size

    v = positive_int(text)
    try:
        check_fe_size(v, file="<cli>", key="--elements")
    except DesignError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc.allowed}") from None
    return v


def int_list(text: str) -> list[int]:
    try:
        vals = [int(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a comma-separated list of whole numbers >= 1") from None
    if not vals or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a comma-separated list of whole numbers >= 1")
    return vals


def elements_list(text: str) -> list[int]:
    """An argparse type: comma-separated FE element counts per link, each within the FE size
    budget (as :func:`elements_per_link`)."""
    from ..params import check_fe_size

    vals = int_list(text)
    for v in vals:
        try:
            check_fe_size(v, file="<cli>", key="--elements")
        except DesignError as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {v} elements per link: {exc.allowed}") from None
    return vals


def path_text(text: str) -> str:
    """An argparse type: a file or folder name (an empty one would stand for the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: must be a file or folder name (this one is empty)")
    return text


path_text.__name__ = "file or folder name"


def check_out_folder(path: str | Path, option: str = "--out") -> Path:
    """An output folder named on the command line, checked before any work and creating nothing.

    It must be a folder, or a path whose nearest existing ancestor is a folder a file can be
    created in (the run makes the missing levels when it writes).  Anything else is a
    :class:`~flexctl.exceptions.DesignError` naming ``option``, the value and why.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise DesignError("<cli>", option, str(path), "a writable folder (this is a file)")
    _check_writable_base(p, option, str(path), "a writable folder")
    return p


def check_out_file(path: str | Path, option: str = "--out") -> Path:
    """An output file named on the command line: not a folder, and in a folder it can be written
    in (or one that can be created); checked before any work, creating nothing."""
    p = Path(path)
    if p.is_dir():
        raise DesignError("<cli>", option, str(path), "a file to write (this is a folder)")
    if p.exists() and not p.is_file():
        raise DesignError("<cli>", option, str(path), "a regular file to write (not a device, pipe or socket)")
    _check_writable_base(p.parent, option, str(path), "a file in a writable folder")
    return p


def _check_writable_base(folder: Path, option: str, value: str, allowed: str) -> None:
    import tempfile

    base = folder
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise DesignError("<cli>", option, value, f"{allowed} ({base} is a file)")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as exc:
        raise DesignError("<cli>", option, value, f"{allowed} (no file can be created in {base}: {exc.strerror or exc})") from None


def probe_scheduler(address: str) -> None:
    """A ``tcp://`` / ``tls://`` Dask scheduler address (``--scheduler``) must accept a connection:
    checked before anything is synthesized or written (other schemes are left to Dask)."""
    import socket
    from urllib.parse import urlsplit

    allowed = "a reachable Dask scheduler address such as tcp://host:8786"
    try:
        u = urlsplit(address if "://" in address else f"tcp://{address}")
    except ValueError:                  # e.g. an unclosed IPv6 bracket
        raise DesignError("<cli>", "--scheduler", address, allowed) from None
    if u.scheme not in ("tcp", "tls"):
        return
    try:
        host, port = u.hostname, u.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise DesignError("<cli>", "--scheduler", address, allowed)
    try:
        socket.create_connection((host, port), timeout=5).close()
    except OSError as exc:
        raise DesignError("<cli>", "--scheduler", address,
                          f"{allowed} (nothing accepts connections at {host}:{port}: {exc.strerror or exc})") from None

import sys

from ._interrupt import install as _install_sigint, received as _received


def _interrupted() -> None:
    sys.stderr.write("flexctl: interrupted\n")
    sys.exit(130)


_install_sigint()
try:
    from .cli import main
except KeyboardInterrupt:               # Ctrl-C while the command line itself is imported
    _interrupted()
except Exception:
    if not _received():                 # an error of its own, not one a Ctrl-C broke off
        raise
    _interrupted()

sys.exit(main())

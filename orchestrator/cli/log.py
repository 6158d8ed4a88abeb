"""What the command line says on stderr: the standard ``logging`` module, one handler.

Results (the verdict line, the summary numbers, the paths written) are printed on stdout by the
command modules, whatever the level, so a script can capture them.  Everything else (the phases
of a campaign or study, what a release is doing, warnings) is a logger call in the library
(``logging.getLogger(__name__)`` under ``orchestrator``) and goes to stderr at the level the
flags choose:

    (none)  INFO     phase and progress lines, warnings, errors
    -v      DEBUG    and what each layer is doing (FMUs loaded, releases set up and finished)
    -q      WARNING  warnings and errors only (and no progress bar)
    -qq     ERROR    errors only

The flags go before the command (``storesep -v run ...``) or after it (``storesep run -q ...``);
each -v cancels one -q.  While a progress bar (tqdm) is on screen, a line is written above it.
"""

from __future__ import annotations

import argparse
import logging
import sys

LOGGER = "orchestrator"  # every library logger is a child of it


class _Formatter(logging.Formatter):
    def format(self, record) -> str:
        msg = record.getMessage()
        if record.exc_info:
            msg += "\n" + self.formatException(record.exc_info)
        if record.levelno == logging.INFO:
            return msg
        if record.levelno <= logging.DEBUG:
            return f"debug [{record.name}]: {msg}"
        return f"{record.levelname.lower()}: {msg}"


class StderrHandler(logging.Handler):
    """Writes to the current ``sys.stderr`` (looked up at each line, so a redirected stderr is honoured);
    through ``tqdm.write`` when tqdm is loaded, so that a line does not break a progress bar."""

    def emit(self, record) -> None:
        try:
            msg = self.format(record)
            tqdm = sys.modules.get("tqdm")
            if tqdm is not None and getattr(tqdm.tqdm, "_instances", None):
                tqdm.tqdm.write(msg, file=sys.stderr)
            else:
                sys.stderr.write(msg + "\n")
                sys.stderr.flush()
        except Exception:  # pragma: no cover - logging must never break a command
            self.handleError(record)


def level_for(verbose: int = 0, quiet: int = 0) -> int:
    n = int(verbose or 0) - int(quiet or 0)
    if n >= 1:
        return logging.DEBUG
    if n == 0:
        return logging.INFO
    return logging.WARNING if n == -1 else logging.ERROR


def add_verbosity_args(parser, after_command: bool = False) -> None:
    """-v/--verbose and -q/--quiet (both repeatable).  Before the command they set ``verbose`` and
    ``quiet``; after it ``verbose_after`` and ``quiet_after`` (absent unless given), added up by
    :func:`level_from_args`."""
    suffix = "_after" if after_command else ""
    default = {"default": argparse.SUPPRESS} if after_command else {"default": 0}
    g = parser.add_argument_group("messages on stderr (results always go to stdout)")
    g.add_argument("-v", "--verbose", action="count", dest=f"verbose{suffix}", **default,
                   help="more detail: -v debug lines")
    g.add_argument("-q", "--quiet", action="count", dest=f"quiet{suffix}", **default,
                   help="less: -q warnings and errors only (no progress bar), -qq errors only")


def level_from_args(args) -> int:
    return level_for(getattr(args, "verbose", 0) + getattr(args, "verbose_after", 0),
                     getattr(args, "quiet", 0) + getattr(args, "quiet_after", 0))


def configure(level: int = logging.INFO):
    """Send the package's log lines at ``level`` and above to stderr (one handler); returns a function
    that puts the logger back as it was (cli/main.py calls it when the command ends, so that a test or
    a program calling ``main`` twice does not keep the first command's level)."""
    logger = logging.getLogger(LOGGER)
    old_level, old_handlers = logger.level, list(logger.handlers)
    for h in old_handlers:
        if isinstance(h, StderrHandler):
            logger.removeHandler(h)
    handler = StderrHandler()
    handler.setFormatter(_Formatter())
    logger.addHandler(handler)
    logger.setLevel(level)

    def restore() -> None:
        logger.removeHandler(handler)
        for h in old_handlers:
            if h not in logger.handlers:
                logger.addHandler(h)
        logger.setLevel(old_level)

    return restore


def to_stderr(msg: str, flush: bool = False) -> None:
    """``msg`` on the standard error; nothing when that stream is closed (``2>&1 | head``): a
    message that cannot be shown must not change the command's exit code."""
    try:
        print(msg, file=sys.stderr, flush=flush)
    except (BrokenPipeError, ValueError):
        pass

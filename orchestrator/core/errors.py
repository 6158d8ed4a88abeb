"""The two kinds of failure every command distinguishes, and their exit codes.

``InputError``       bad input: a file, a field, a flag or a value outside its range.  The
                     message names the file (and line or field) or the flag, and what is
                     allowed.  Every module's own error class for bad input derives from it
                     (CaseError, GeometryError, AeroDataError, FMUContractError, ...).
``SimulationError``  a release that could not be completed: an FMU call that failed, a
                     numerical blow-up.  The message carries the FMU's own log.

Exit codes of every command (README, ``storesep --help``):

    0  pass (a campaign or study: every release ran, whatever the verdicts)
    1  fail: the verdict is FAIL
    2  bad input or usage (InputError); nothing is written
    3  a simulation could not be completed (SimulationError)
    4  inconclusive: the release ended before its minimum distance was bracketed, so
       no verdict can be given
  141  the reader of the standard output went away (``| head``) and the command had no other
       code to give (it was cut in the middle of its output, or it passed): what was written is
       complete (files are written atomically), the rest of the output is dropped without a
       traceback (the code a shell gives a tool stopped by SIGPIPE).  A fail, a failed
       simulation or bad input keeps its own code; a closed standard error changes no code
"""

from __future__ import annotations

EXIT_PASS = 0
EXIT_FAIL = 1
EXIT_USAGE = 2
EXIT_SIMULATION = 3
EXIT_INCONCLUSIVE = 4
EXIT_PIPE = 141

EXIT_CODES = {
    EXIT_PASS: "pass (campaigns and studies: every release ran)",
    EXIT_FAIL: "fail verdict",
    EXIT_USAGE: "bad input or usage; nothing written",
    EXIT_SIMULATION: "a simulation could not be completed (FMU error, blow-up)",
    EXIT_INCONCLUSIVE: "inconclusive: the release ended before its minimum distance was bracketed",
    EXIT_PIPE: "the reader of the output closed it (e.g. | head); files written are complete",
}


class InputError(ValueError):
    """Bad input; the message names the file, the field (or flag) and what is allowed."""


class SimulationError(RuntimeError):
    """A release that could not be completed (FMU error, numerical blow-up)."""

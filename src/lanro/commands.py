"""What every command-line tool of the toolkit shares: argument types that check their range at parse
time, a parser whose errors are one line, the options a user actually typed, and one place that turns
user errors, operating-system faults and Ctrl-C into a one-line message and an exit code.

Exit codes: 0 success, 1 a problem with data, files or the system (the message names the path and the
fix), 2 a bad argument, 3 a quality gate not passed (HIPSS), 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM, handled like Ctrl-C).
"""

from __future__ import annotations

import argparse
import copy
import errno
import math
import os
import re
import sys
from collections.abc import Callable, Sequence

from lanro.locking import Busy
from lanro.ownership import ReplaceRefused
from lanro.settings import SettingError
from lanro.stopping import Terminated, forget_unhandled_interrupt, stop_on_signals

EXIT_ERROR, EXIT_USAGE, EXIT_GATE, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 2, 3, 130, 143


class UserError(Exception):
    """A problem the user can fix; the message says what and how. ``code`` is the exit code."""

    def __init__(self, message: str, code: int = EXIT_ERROR) -> None:
        super().__init__(message)
        self.code = code


def _worth_showing(default: object) -> bool:
    return not (default is None or default is False or default == argparse.SUPPRESS or default in ([], ()))


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` shows every option's default, and descriptions keep their line breaks."""

    def add_argument(self, action: argparse.Action) -> None:  # noqa: D102 - argparse's hook
        if not action.help and action.option_strings and _worth_showing(action.default):
            action = copy.copy(action)
            action.help = "default: %(default)s"
        super().add_argument(action)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        help_text = action.help or ""
        if not _worth_showing(action.default) or "default" in help_text:  # or the text says it
            return action.help  # nothing worth showing: unset, an off switch, or shown already
        return super()._get_help_string(action)


class LanroArgumentParser(argparse.ArgumentParser):
    """An argument parser whose errors are a single line naming the option, then exit code 2, and whose
    ``--help`` shows every default (:class:`HelpFormatter`)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs["formatter_class"] = HelpFormatter
        kwargs.setdefault("allow_abbrev", False)  # --mode must never be read as --model
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):  # noqa: D102 - argparse's hook
        parsed, extras = super().parse_known_args(args, namespace)
        for action in self._actions:
            value = getattr(parsed, action.dest, None) if action.option_strings else None
            values = value if isinstance(value, list) else [value]
            if value is not action.default and any(isinstance(v, str) and not v.strip() for v in values):
                what = (action.metavar or action.dest).lower().replace("_", " ")
                self.error(f"argument {action.option_strings[0]}: an empty value: give a {what}")
        return parsed, extras

    def error(self, message: str) -> None:  # noqa: D102 - argparse's hook
        message = re.sub(r"argument (--[\w-]+)(?:/--[\w-]+)+:", r"argument \1:", message)  # one name
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# --- argument types ---------------------------------------------------------------------------------


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is too small: use an integer of at least {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def int_in(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``low..high``."""

    def parse(text: str) -> int:
        value = int_at_least(low)(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"{value} is too large: use an integer in {low}..{high}")
        return value

    parse.__name__ = f"integer in {low}..{high}"
    return parse


FLOAT32_MAX = 3.4028234663852886e38


def float_in(
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> Callable[[str], float]:
    """An argparse type: a finite number in the interval [low, high] (ends open where asked)."""
    left = "(" if low_open else "["
    right = ")" if high_open else "]"
    span = f"{left}{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}{right}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number: use one in {span}")
        if abs(value) > FLOAT32_MAX:  # datasets, networks and metrics hold numbers as float32
            within = "" if low is None and high is None else f"; use one in {span}"
            raise argparse.ArgumentTypeError(
                f"{text} does not fit a 32-bit float (at most {FLOAT32_MAX:.3g} in size){within}"
            )
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and (value >= high if high_open else value > high)
        if too_low or too_high:
            raise argparse.ArgumentTypeError(f"{value:g} is out of range: use a number in {span}")
        return value

    parse.__name__ = f"number in {span}"
    return parse


SEED_MAX = 2**31 - 1  # the range every library a seed reaches accepts (numpy, torch, the simulator)
probability = float_in(0.0, 1.0)
seed_value = int_in(0, SEED_MAX)
positive_int = int_at_least(1)
finite_float = float_in()
positive_float = float_in(0.0, low_open=True)
non_negative_float = float_in(0.0)


def given_options(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> set[str]:
    """The destinations of the options the user typed (defaults excluded), to refuse options that
    do not apply instead of ignoring them."""
    quiet = argparse.ArgumentParser(add_help=False, allow_abbrev=parser.allow_abbrev)
    for action in parser._actions:  # the same options, every default suppressed
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        kwargs = {"dest": action.dest, "default": argparse.SUPPRESS}
        if isinstance(action, argparse._StoreConstAction | argparse._StoreTrueAction):
            quiet.add_argument(*action.option_strings, action="store_const", const=True, **kwargs)
        elif isinstance(action, argparse._AppendAction):
            quiet.add_argument(*action.option_strings, action="append", **kwargs)
        else:
            quiet.add_argument(*action.option_strings, nargs=action.nargs, **kwargs)
    namespace, _ = quiet.parse_known_args(list(sys.argv[1:] if argv is None else argv))
    return set(vars(namespace))


def refuse_options(given: set[str], names: Sequence[str], why: str) -> None:
    """Raise a usage :class:`UserError` when any option of ``names`` (destinations) was typed."""
    typed = [name for name in names if name in given]
    if typed:
        flags = ", ".join("--" + name.replace("_", "-") for name in typed)
        raise UserError(f"{flags} {'does' if len(typed) == 1 else 'do'} not apply {why}", EXIT_USAGE)


# --- faults -----------------------------------------------------------------------------------------

OS_FIXES = {
    errno.ENOSPC: "free some disk space (or choose another location) and rerun",
    errno.EDQUOT: "free some of your disk quota and rerun",
    errno.EFBIG: "the file size limit was reached: raise it (ulimit -f) or choose another location",
    errno.EROFS: "the filesystem is read-only: choose a writable location",
    errno.EACCES: "permission denied: choose a location you can write to",
    errno.EPERM: "operation not permitted: choose a location you can write to",
    errno.ENOTDIR: "a parent of the path is a file, not a directory: choose another location",
    errno.EISDIR: "the path is a directory where a file was expected",
    errno.ENOENT: "the path does not exist",
    errno.ENAMETOOLONG: "the path is too long",
}


def _file_on_the_way(path: str) -> bool:
    """Whether ``path`` or one of its parents is an existing file (where a directory was to be made)."""
    while path and path != os.path.dirname(path):
        if os.path.lexists(path) and not os.path.isdir(path):
            return True
        path = os.path.dirname(path)
    return False


def describe_os_error(error: OSError) -> str:
    """One line naming the path of an operating-system error, what happened and the fix."""
    where = error.filename if error.filename is not None else None
    if error.filename2 is not None:
        where = f"{error.filename} -> {error.filename2}"
    reason = error.strerror or str(error) or type(error).__name__
    fix = OS_FIXES.get(error.errno or 0, "check the path and rerun")
    if error.errno == errno.EEXIST and error.filename is not None and _file_on_the_way(str(error.filename)):
        reason, fix = "a parent of the path is a file, not a directory", "choose another location"
    if where is None:
        return f"{reason}: {fix}"
    return f"{where}: {reason}: {fix}"


def run_command(
    prog: str,
    body: Callable[[], int],
    user_errors: tuple[type[BaseException], ...] = (),
    on_interrupt: Callable[[], str] | None = None,
) -> int:
    """Run a command's body and turn failures a user can act on into one line on stderr.

    ``user_errors`` are the command's own error types (exit 1); :class:`UserError` carries its code;
    a plain ``ValueError`` is a bad argument (exit 2); ``OSError`` names its path (exit 1);
    Ctrl-C prints ``on_interrupt()`` (what was kept and how to continue) and exits 130; SIGTERM does the
    same and exits 143.
    """
    try:
        with stop_on_signals():
            return body()
    except UserError as error:
        return fail(prog, str(error), error.code)
    except (Busy, ReplaceRefused) as error:
        return fail(prog, str(error), EXIT_ERROR)
    except KeyboardInterrupt as stop:
        forget_unhandled_interrupt()  # handled here: the exit code is ours, not "killed by SIGINT"
        note = on_interrupt() if on_interrupt is not None else "nothing was written"
        if isinstance(stop, Terminated):
            return fail(prog, f"terminated; {note}", EXIT_TERMINATED, label="")
        return fail(prog, f"interrupted; {note}", EXIT_INTERRUPTED, label="")
    except user_errors as error:
        return fail(prog, str(error), EXIT_ERROR)
    except OSError as error:
        return fail(prog, describe_os_error(error), EXIT_ERROR)
    except SettingError as error:  # a configuration's setting: named as the option it came from
        return fail(prog, error.as_option(), EXIT_USAGE)
    except ValueError as error:  # a bad value that could only be checked after parsing
        return fail(prog, str(error), EXIT_USAGE)


def run_main(
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None,
    body: Callable[[argparse.Namespace, set[str]], int],
    user_errors: tuple[type[BaseException], ...] = (),
    on_interrupt: Callable[[argparse.Namespace], str] | None = None,
) -> int:
    """Parse ``argv`` (errors: one line, exit 2), then :func:`run_command` ``body(args, given)`` where
    ``given`` holds the options the user typed."""
    args = parser.parse_args(argv)
    given = given_options(parser, argv)
    note = (lambda: on_interrupt(args)) if on_interrupt is not None else None
    return run_command(parser.prog, lambda: body(args, given), user_errors, note)


def fail(prog: str, message: str, code: int, label: str = "error: ") -> int:
    """Print ``prog: error: message`` as one line on stderr and return ``code``."""
    line = " ".join(message.split())
    print(f"{prog}: {label}{line}", file=sys.stderr)
    return code

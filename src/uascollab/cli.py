"""The ``uascollab`` command line: a thin layer over importable functions.

Each command group lives in :mod:`uascollab.commands` as a module with a
``register(subparsers)`` function that adds its sub-command(s) and sets
``func`` on the parsed namespace. ``func(args)`` returns the exit code.

Exit codes:

- 0 success;
- 1 a check found a problem (for example an unsafe net);
- 2 bad input or an impossible request (a usage error, or any
  :class:`~uascollab.errors.UascollabError`: one message naming the file, field and
  value);
- 3 an internal error (a bug): one short message saying where the full traceback was
  written (a ``uascollab-error-*.log`` file in the temporary folder) and how to report
  it; the traceback itself is never printed on the terminal;
- 130 interrupted (Ctrl-C), 143 terminated (SIGTERM); temporary folders are removed.

Every command takes ``-v`` (``-vv``) for more log output on stderr (INFO, DEBUG) and
``-q`` for errors only; the default shows warnings.
"""

from __future__ import annotations

import argparse
import errno
import gc
import importlib
import logging
import os
import platform
import sys
import tempfile
import traceback
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TextIO

from uascollab import __version__
from uascollab.errors import UascollabError, short_repr
from uascollab.outdir import Terminated, sigterm_raises

#: Every command and the module under :mod:`uascollab.commands` that registers it, in
#: the order ``--help`` lists them. A command line naming one of these imports only
#: its module (the others import scipy, matplotlib and the planners: a second or more);
#: a test checks this table against what the modules register.
COMMANDS: dict[str, str] = {
    "run": "run",
    "validate": "validate",
    "scenario": "scenario",
    "map": "map",
    "petri": "petri",
    "intent-eval": "intent_eval",
    "intent-loso": "intent_eval",
    "compare": "compare",
    "sweep": "sweep",
    "sweep-report": "sweep",
    "sweep-upgrade": "sweep",
    "bench": "bench",
    "fleet-campaign": "fleet",
}

#: Command modules under :mod:`uascollab.commands`, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(COMMANDS.values()))

#: Exit code of a check that found a problem.
EXIT_PROBLEM = 1
#: Exit code of bad input or an impossible request.
EXIT_BAD_INPUT = 2
#: Exit code of an internal error (a bug).
EXIT_INTERNAL = 3
#: Exit code when standard output is a pipe whose reader has gone (``uascollab ... |
#: head``): 128 + SIGPIPE, what a shell reports for a program the signal stopped.
EXIT_BROKEN_PIPE = 141

#: Where to report an internal error.
REPORT_HINT = (
    "please report it on the uascollab issue tracker, attaching that file and the "
    "input files (remove anything private first)"
)

log = logging.getLogger("uascollab")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit with code 2 and a one-line hint."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_verbosity(parser: argparse.ArgumentParser, *, top: bool = False) -> None:
    """Add ``-v/--verbose`` and ``-q`` (``--quiet`` unless the command has its own)."""
    default = None if not top else 0
    taken = parser._option_string_actions
    if "-v" not in taken:
        parser.add_argument("-v", "--verbose", action="count", default=default,
                            dest="verbose" if top else "sub_verbose",
                            help="more log output on stderr (-vv: debug)")
    if "-q" not in taken:
        names = ("-q",) if "--quiet" in taken else ("-q", "--quiet")
        parser.add_argument(*names, action="store_true", default=None if not top else False,
                            dest="quiet" if "--quiet" in taken else ("log_quiet" if top
                                                                     else "sub_quiet"),
                            help="errors only on stderr" + (
                                " (and what --quiet does)" if "--quiet" in taken else ""))


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield sub
                yield from _subparsers(sub)


def requested_command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names, if it names a known one before any top-level
    ``-h``/``--help``/``--version`` (which need every command); else ``None``.

    The top-level options (``-v``, ``-q``, ``--version``, ``-h``) take no value, so the
    first token not starting with ``-`` is the command.
    """
    for token in argv:
        if token in ("-h", "--help", "--version", "--"):
            return None
        if not token.startswith("-"):
            return token if token in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """Build the argument parser.

    Without ``argv``, or when ``argv`` names no known command (``--help``, a typo), with
    every command; otherwise with only the commands of the module that registers the one
    ``argv`` names (:data:`COMMANDS`), so that ``uascollab intent-eval`` does not import
    the planners and the sweep machinery.
    """
    parser = _Parser(
        prog="uascollab",
        description="Safe human-UAS collaboration: plan, simulate and check.",
        epilog="Exit codes: 0 success, 1 a check found a problem, 2 bad input, "
        "3 internal error (the traceback goes to a log file).",
    )
    parser.add_argument("--version", action="version", version=f"uascollab {__version__}")
    _add_verbosity(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    command = None if argv is None else requested_command(argv)
    modules = COMMAND_MODULES if command is None else (COMMANDS[command],)
    for name in modules:
        try:
            module = importlib.import_module(f"uascollab.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"uascollab.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    for p in _subparsers(parser):
        _add_verbosity(p)
    return parser


def _log_level(args: argparse.Namespace) -> int:
    verbose = (getattr(args, "verbose", 0) or 0) + (getattr(args, "sub_verbose", 0) or 0)
    quiet = bool(getattr(args, "log_quiet", False) or getattr(args, "sub_quiet", False)
                 or getattr(args, "quiet", False))
    if verbose >= 2:
        return logging.DEBUG
    if verbose == 1:
        return logging.INFO
    return logging.ERROR if quiet else logging.WARNING


@contextmanager
def _logging_to_stderr(level: int) -> Iterator[None]:
    """The ``uascollab`` logger prints to stderr at ``level`` within the block.

    Warnings of uascollab's own classes (an old scenario layout, say) go through the same
    logger, as one ``uascollab: WARNING: ...`` line: Python's default display showed the
    library's source path and line, which mean nothing to a user (``-q`` hides them).
    Another library's warnings keep Python's display, and ``-q`` hides them too.
    """
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("uascollab: %(levelname)s: %(message)s"))
    old_level, old_propagate = log.level, log.propagate
    log.addHandler(handler)
    log.setLevel(level)
    log.propagate = False
    show_warning = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        if category.__module__.split(".")[0] == "uascollab":
            log.warning("%s", printable_message(str(message)))
        elif level <= logging.WARNING:  # another library's (matplotlib's missing glyphs)
            show_warning(message, category, filename, lineno, file, line)
        # else -q, errors only: matplotlib's "Glyph ... missing from font(s)" warnings
        # (a CJK or emoji name in a figure) printed our source lines under -q

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = show_warning
        log.removeHandler(handler)
        log.setLevel(old_level)
        log.propagate = old_propagate


def write_crash_log(exc: BaseException, argv: Sequence[str] | None) -> str:
    """Write the traceback of an internal error to a temporary log file; returns its path."""
    fd, path = tempfile.mkstemp(prefix="uascollab-error-", suffix=".log")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(f"uascollab {__version__} internal error\n")
        args = list(argv) if argv is not None else sys.argv[1:]
        fh.write(f"command: uascollab {' '.join(args)}\n")
        fh.write(f"python {platform.python_version()} on {platform.platform()}\n\n")
        fh.write("".join(traceback.format_exception(exc)))
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    try:
        words = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(words)  # imports the command's module (all of them for --help)
        args = parser.parse_args(words)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    except KeyboardInterrupt:  # Ctrl-C while starting up: no traceback either
        print("interrupted", file=sys.stderr)
        return 130
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    with _logging_to_stderr(_log_level(args)):
        log.debug("uascollab %s: %s", __version__, args.command)
        try:
            with sigterm_raises():
                code = int(args.func(args))
        except UascollabError as exc:
            print(f"error: {printable_message(str(exc))}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except SystemExit as exc:
            # rich's Console answers a broken pipe with SystemExit(1) after pointing
            # standard output at os.devnull: the reader of our output left.
            if exc.code == 1 and _stdout_is_devnull():
                return EXIT_BROKEN_PIPE
            raise
        except Terminated:
            print("terminated", file=sys.stderr)
            return 143
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError as exc:
            if not _stdout_is_broken():
                return _internal_error(exc, argv)
            return EXIT_BROKEN_PIPE  # the reader of our output left (``... | head``)
        except OSError as exc:
            if exc.filename is None and exc.errno in _OUTPUT_ERRNOS:
                # Standard output could not be written (``> /dev/full``, a full disk).
                _point_stdout_at_devnull()
                print(f"error: cannot write the output: {exc.strerror or exc}",
                      file=sys.stderr)  # fmt: skip
                return EXIT_BAD_INPUT
            if exc.filename is None or exc.errno not in _PATH_ERRNOS:
                return _internal_error(exc, argv)
            # A path the user gave (an output folder, a file name too long, a read-only
            # place): their input, not a bug.
            print(printable_message(f"error: {_short_path(exc.filename)}: "
                                    f"{exc.strerror or exc}"), file=sys.stderr)  # fmt: skip
            return EXIT_BAD_INPUT
        except Exception as exc:  # a bug: never a raw traceback on the terminal
            bad_environment = _environment_error(exc)
            if bad_environment is not None:
                print(f"error: {printable_message(bad_environment)}", file=sys.stderr)
                return EXIT_BAD_INPUT
            return _internal_error(exc, argv)
    return code


def _environment_error(exc: BaseException) -> str | None:
    """The user's environment, not a bug: matplotlib refuses ``MPLBACKEND`` on import.

    Checked only when matplotlib raises (commands that draw nothing never import it),
    so a bad value costs nothing until a figure is made.
    """
    backend = os.environ.get("MPLBACKEND")
    if backend is None or not isinstance(exc, ValueError):
        return None
    if not str(exc).startswith("Key backend:"):
        return None
    return (f"the environment variable MPLBACKEND={backend!r} is not a matplotlib "
            f"backend: unset it or set it to one matplotlib knows, e.g. MPLBACKEND=agg "
            f"(matplotlib says: {exc})")


def console_main() -> int:
    """The ``uascollab`` console script and ``python -m uascollab``: :func:`main`, then
    :func:`gc.freeze` before the interpreter exits.

    Standard output and error replace the characters their encoding cannot show (``?``)
    instead of failing; a closed standard output (``>&-``) is refused before any work
    (exit 2, "cannot write the output: standard output is closed"). The interpreter's
    last cyclic garbage collection walks every object still alive, and
    scipy, scikit-learn and matplotlib leave millions: it took 1.0-1.4 s after
    ``uascollab intent-eval`` had finished (0.17 s frozen). Freezing moves them out of
    the collector's reach; ``atexit`` handlers and the flushing of open files run as
    before. Only the processes that end here do this: :func:`main` called from Python
    (tests, notebooks) leaves the collector alone.
    """
    for stream in (sys.stdout, sys.stderr):
        # A terminal or pipe that cannot show a character (PYTHONIOENCODING=ascii, LC_ALL=C
        # on an old Python) gets '?' instead of a UnicodeEncodeError after the work is done.
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None and getattr(stream, "errors", "strict") == "strict":
            reconfigure(errors="replace")
    if sys.stdout is None:  # started with standard output closed (``>&-``)
        # print() would drop the output silently and the flush below would fail:
        # refuse before any work whose verdict or text would be lost
        if sys.stderr is not None:
            print("error: cannot write the output: standard output is closed",
                  file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    code = main()
    try:
        sys.stdout.flush()  # a small output is still buffered: fail here, not at exit
    except BrokenPipeError:
        _point_stdout_at_devnull()
        code = code or EXIT_BROKEN_PIPE
    except OSError as exc:
        if exc.errno not in _OUTPUT_ERRNOS:
            raise
        _point_stdout_at_devnull()
        print(f"error: cannot write the output: {exc.strerror or exc}", file=sys.stderr)
        code = code or EXIT_BAD_INPUT
    gc.freeze()
    return code


#: ``errno`` values of an OSError that concern a path the user chose (exit 2, not 3).
_PATH_ERRNOS = frozenset({
    errno.ENAMETOOLONG, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC,
    errno.EDQUOT, errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EBUSY, errno.EEXIST,
    errno.ELOOP, errno.EXDEV, errno.ETXTBSY, errno.ENOTEMPTY,
})  # fmt: skip


#: ``errno`` values of an OSError writing standard output (no file name) that concern
#: where the output goes, not a bug.
_OUTPUT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG})

#: Longest error message printed whole; a longer one keeps its start and end.
MAX_MESSAGE_CHARS = 2000


def printable_message(message: str, limit: int = MAX_MESSAGE_CHARS, *,
                      keep: str = "\n\t") -> str:
    """``message`` safe for a terminal: control characters (an escape sequence in a file
    name, say) shown as ``\\x1b``-style escapes, and at most ``limit`` characters (the
    start and the end of a longer one, with the number of characters left out).
    ``keep`` are the control characters printed as they are (``""`` for a one-line name
    in a title: a newline in a scenario's name split the run's table title)."""
    out = "".join(
        ch if ch.isprintable() or ch in keep else ch.encode("unicode_escape").decode("ascii")
        for ch in message
    )
    if len(out) > limit:
        head, tail = out[: limit * 3 // 4], out[-(limit // 5):]
        out = f"{head} [... {len(out) - len(head) - len(tail)} characters ...] {tail}"
    return out


def _point_stdout_at_devnull() -> None:
    """Point file descriptor 1 at ``os.devnull``: what is still buffered for a stdout that
    cannot be written then goes nowhere, and the interpreter's last flush succeeds."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # a replaced sys.stdout (tests)
        pass


def _stdout_is_devnull() -> bool:
    """Whether file descriptor 1 is now ``os.devnull`` (rich points it there on a broken
    pipe)."""
    try:
        here, null = os.fstat(sys.stdout.fileno()), os.stat(os.devnull)
    except (OSError, ValueError, AttributeError):
        return False
    return (here.st_dev, here.st_ino, here.st_rdev) == (null.st_dev, null.st_ino, null.st_rdev)


def _stdout_is_broken() -> bool:
    """Whether standard output is a pipe nobody reads any more; if so, point it at
    ``os.devnull`` so that the interpreter's last flush does not fail again."""
    try:
        import select

        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        events = dict(poller.poll(0)).get(sys.stdout.fileno(), 0)
    except (OSError, ValueError, AttributeError):  # no file descriptor, or no poll()
        return False
    if not events & select.POLLERR:  # a pipe's write end reports POLLERR once unread
        return False
    _point_stdout_at_devnull()
    return True


def _short_path(name: object, limit: int = 120) -> str:
    text = os.fsdecode(name) if isinstance(name, str | bytes | os.PathLike) else str(name)
    return short_repr(text, limit)


def _internal_error(exc: BaseException, argv: Sequence[str] | None) -> int:
    """Say an internal error happened and where its traceback is; returns exit code 3."""
    try:
        path = write_crash_log(exc, argv)
        where = f"the full traceback is in {path}"
    except OSError:
        where = "the traceback could not be written to a log file"
    print(f"internal error ({type(exc).__name__}): this is a bug in uascollab, not "
          f"in your input; {where}; {REPORT_HINT}", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Running a command line: one-line errors, and SIGINT / SIGTERM handled alike.

:func:`run_cli` runs a typer app the way every ``canopy`` entry point does (:func:`main`):

* a :class:`~scenes.errors.CanopyError`, a usage error (unknown option, ``--width abc``) or an
  operating-system error (disk full, ...) ends with exactly one line ``canopy: error: ...`` on stderr and
  exit status 2 (a CanopyError's own code);
* SIGINT (Ctrl-C) and SIGTERM (what CI time-outs and ``timeout`` send) raise :class:`Interrupted` in the
  main thread, so every ``finally`` runs: atomic writes remove their temporary files
  (:mod:`scenes.atomic`), a validation run removes its unfinished output folder. The command exits
  with 128 + the signal number (130, 143) and one line on stderr. A second signal during that clean-up
  is ignored.
"""

from __future__ import annotations

import errno
import os
import signal
import sys

from scenes.errors import CanopyError

__all__ = ["Interrupted", "run_cli", "main", "handle_signals", "check_interrupted", "received_signal"]

#: the signal received while :class:`handle_signals` is active (None: none)
_received: int | None = None


def received_signal() -> int | None:
    """The SIGINT / SIGTERM received so far, or None."""
    return _received


def check_interrupted() -> None:
    """Raise :class:`Interrupted` again if a signal arrived: its first exception may have been swallowed
    (a signal inside C code that calls back into Python surfaces as a SystemError, or an ``except
    Exception`` caught it). :mod:`scenes.atomic` calls this before committing any output."""
    if _received is not None:
        raise Interrupted(_received)


class Interrupted(BaseException):
    """Raised by the SIGINT / SIGTERM handler (a BaseException: ``except Exception`` does not swallow it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class handle_signals:
    """Context manager: SIGINT and SIGTERM raise :class:`Interrupted` (once); old handlers come back on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self._old: dict[int, object] = {}
        self.received: int | None = None

    def _handler(self, signum, frame) -> None:
        global _received
        if self.received is not None:
            return  # already stopping: let the clean-up finish
        self.received = _received = signum
        raise Interrupted(signum)

    def __enter__(self) -> "handle_signals":
        global _received
        _received = None
        for s in self.SIGNALS:
            try:
                self._old[s] = signal.signal(s, self._handler)
            except (ValueError, OSError):  # not the main thread
                pass
        return self

    def __exit__(self, *exc) -> None:
        global _received
        _received = None
        for s, old in self._old.items():
            try:
                signal.signal(s, old)
            except (ValueError, OSError):
                pass


def _error(message: str) -> None:
    print(f"canopy: error: {' '.join(str(message).split())}", file=sys.stderr)


def run_cli(app, *, args: list[str] | None = None, prog_name: str = "canopy") -> int:
    """Run typer ``app`` with ``args`` (default ``sys.argv[1:]``); returns the exit status (never raises
    for bad input or signals). ``main`` functions pass it to ``sys.exit``."""
    import typer

    try:
        from typer._click import exceptions as click_exceptions  # typer >= 0.2x vendors click
    except ImportError:  # older typer on click
        from click import exceptions as click_exceptions

    try:
        with handle_signals() as signals:
            try:
                rv = app(args=args, prog_name=prog_name, standalone_mode=False)
                check_interrupted()
            except Interrupted:
                raise
            except BaseException:
                if signals.received is not None:  # the signal's exception came back as another one
                    raise Interrupted(signals.received) from None
                rv = _report(sys.exc_info()[1], click_exceptions, typer)
    except Interrupted as exc:
        global _last_interrupt
        _last_interrupt = exc.signum
        name = signal.Signals(exc.signum).name
        print(f"canopy: interrupted by {name}; partial outputs removed", file=sys.stderr)
        return exc.exit_code
    return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0


_last_interrupt: int | None = None


def main(app) -> None:
    """A console-script entry point: :func:`run_cli`, then exit with its status. After a signal the
    clean-up has run (temporary files removed), and the process ends without the interpreter's
    finalisation: native libraries stopped mid-work (Dr.Jit's worker threads, a GL context) can abort
    in it, which would turn exit 143 into a crash."""
    code = run_cli(app)
    if _last_interrupt is not None:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        os._exit(code)
    sys.exit(code)


def _report(exc: BaseException, click_exceptions, typer) -> int:
    """One line for an error a user can act on, and the exit status; anything else propagates."""
    try:
        raise exc
    except CanopyError as exc:
        _error(exc)
        return exc.exit_code
    except click_exceptions.NoArgsIsHelpError as exc:
        exc.show()
        return exc.exit_code
    except click_exceptions.UsageError as exc:
        hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        _error(exc.format_message() + hint)
        return 2
    except typer.Abort:
        _error("aborted")
        return 1
    except click_exceptions.ClickException as exc:
        _error(exc.format_message())
        return exc.exit_code
    except OSError as exc:
        if exc.errno == errno.EPIPE:
            return 1
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}; check the path, free space and permissions")
        return 2
    except MemoryError:
        _error("out of memory; use smaller sizes (images, textures, frames)")
        return 2

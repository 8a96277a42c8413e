"""What every command shares: the stderr console, error handling, progress, JSON output.

Commands raise :class:`mvcap.errors.MvcapInputError` for bad input; ``entry``
in :mod:`mvcap.cli.main` turns it into one paragraph on stderr and exit code 2.
Logs and progress go to stderr; only ``--json`` output goes to stdout. Log lines are never wrapped (a
path split over two lines breaks ``grep``), on a terminal or not.
"""

from __future__ import annotations

import inspect
import json
import sys
import time
import typing
from contextlib import contextmanager
from typing import Callable, Iterator

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from typer.core import TyperCommand

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import _json_default

console = Console(stderr=True, highlight=False)
STATE = {"debug": False}


def log(message: str) -> None:
    """One log line on stderr, never wrapped (rich would wrap it at the terminal's width, or at 80 columns
    outside a terminal)."""
    console.print(message, markup=False, soft_wrap=True)


def print_json(obj: dict) -> None:
    """The single JSON summary of ``--json``, on stdout: ``"ok": true`` first unless ``obj`` says otherwise
    (a failure's ``{"ok": false, ...}`` is printed by :func:`mvcap.cli.main.entry`)."""
    sys.stdout.write(json.dumps({"ok": True, **obj}, default=_json_default) + "\n")
    sys.stdout.flush()


class _PlainProgress:
    """Progress as occasional plain lines, for logs and pipes (no terminal)."""

    def __init__(self, description: str, total: int | None, unit: str) -> None:
        self.description, self.total, self.unit = description, total, unit
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self._shown = -1  # the count the last line showed

    def advance(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self._last >= 5.0 or (self.total is not None and self.done >= self.total):
            self._last = now
            rate = self.done / max(now - self.start, 1e-9)
            tot = f"/{self.total}" if self.total else ""
            eta = f", ETA {max(self.total - self.done, 0) / max(rate, 1e-9):.0f} s" if self.total else ""
            log(f"{self.description}: {self.done}{tot} {self.unit} ({rate:.1f} {self.unit}/s{eta})")
            self._shown = self.done

    def finish(self) -> None:
        """The work ended well: a last line with the count done, unless the last line showed it."""
        if self._shown != self.done or self.total != self.done:
            seconds = time.perf_counter() - self.start
            log(f"{self.description}: {self.done} {self.unit}, done in {seconds:.1f} s")


class _RichProgress:
    def __init__(self, progress: Progress, task) -> None:
        self._p, self._task = progress, task

    def advance(self, n: int = 1) -> None:
        self._p.advance(self._task, n)
        speed = self._p.tasks[self._task].speed
        self._p.update(self._task, rate=f"{speed:.1f}/s" if speed else "")

    def finish(self) -> None:
        """The work ended well: the bar shows complete (100 %, rich's finished style). A total that was an upper
        bound (the fit's evaluation budget, when it converges early) or unknown becomes the count done."""
        done = self._p.tasks[self._task].completed
        self._p.update(self._task, total=done, completed=done)


@contextmanager
def progress(description: str, total: int | None, unit: str = "frames") -> Iterator[_PlainProgress | _RichProgress]:
    """A progress reporter with ``.advance(n)``: a rich bar (count, rate, ETA) on a
    terminal, plain lines every few seconds elsewhere. When the block ends without an exception the bar is
    shown complete (and a plain last line says done); after an exception it stays where the work stopped."""
    if console.is_terminal:
        columns = [
            TextColumn("{task.description}", markup=False),  # it holds camera and file names: never markup
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[unit]}"),
            TextColumn("[cyan]{task.fields[rate]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
        ]
        with Progress(*columns, console=console, transient=False) as p:
            task = p.add_task(description, total=total, unit=unit, rate="")
            bar = _RichProgress(p, task)
            yield bar
            bar.finish()
    else:
        bar = _PlainProgress(description, total, unit)
        yield bar
        bar.finish()


def parse_assignments(values: list[str] | None, option: str, convert=str) -> dict:
    """Parse repeated ``NAME=VALUE`` options (``--offset cam1=0.25``) into a dict."""
    out = {}
    for item in values or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise MvcapInputError(f"{option} {item!r}: expected NAME=VALUE")
        try:
            out[name] = convert(value)
        except ValueError:
            raise MvcapInputError(
                f"{option} {item!r}: the value {value!r} is not a valid {getattr(convert, '__name__', 'value')}"
            ) from None
    return out


def settings_command(settings_type: type) -> Callable[[Callable], Callable]:
    """Decorator: the command function ``run(settings)`` becomes a typer command whose arguments and options are the
    fields of the frozen dataclass ``settings_type`` (each field's default is its ``typer.Argument`` / ``typer.Option``
    declaration: the flag, its default and its help); ``run``'s docstring is the command's help.

    Typer reads a command's options from its function's signature: ``run`` shows the dataclass's. Its command class
    (``command_class``, which :func:`mvcap.cli.main.make_app` hands to typer) then calls ``run`` with one
    ``settings_type`` built from the click context's parameters, so a name the dataclass does not declare is an error."""

    def wrap(run: Callable) -> Callable:
        class SettingsCommand(TyperCommand):
            def invoke(self, ctx):
                return ctx.invoke(run, settings_type(**ctx.params))

        run.__signature__ = inspect.signature(settings_type)
        run.__annotations__ = typing.get_type_hints(settings_type)
        run.command_class = SettingsCommand
        return run

    return wrap

"""The ``mvcap`` command: a Typer app that gathers one module per command group.

Exit codes: 0 success, 2 bad input or usage, 1 internal error. ``--debug``
shows tracebacks; without it a bad-input error is one paragraph on stderr.
"""

from __future__ import annotations

import errno
import importlib
import sys

import typer
from rich.markup import escape

from mvcap.cli.common import STATE, console, print_json
from mvcap.errors import MvcapInputError
from mvcap.io.threads import set_openmp_wait_policy

#: OSErrors from the machine rather than from mvcap: no permission, read-only, disk or quota full
_ENVIRONMENT_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT}
_INTERRUPTED = "interrupted (Ctrl-C): stages that finished are kept in the run folder; the same command resumes there"

# (module, attribute, kind, name): "group" attributes are Typer apps added as
# sub-command groups; "command" attributes are functions registered as commands.
_COMMANDS = [
    ("mvcap.cli.calib", "app", "group", "calib"),
    ("mvcap.cli.sync", "sync", "command", "sync"),
    ("mvcap.cli.run", "run", "command", "run"),
    ("mvcap.cli.batch", "batch", "command", "batch"),
    ("mvcap.cli.models", "app", "group", "models"),
    ("mvcap.cli.detect", "detect", "command", "detect"),
    ("mvcap.cli.body", "app", "group", "body"),
    ("mvcap.cli.export", "export", "command", "export"),
    ("mvcap.cli.eval", "eval_", "command", "eval"),
    ("mvcap.cli.synth", "synth", "command", "synth"),
    ("mvcap.cli.train", "train", "command", "train"),
    ("mvcap.cli.train", "validate", "command", "validate"),
    ("mvcap.cli.render", "render", "command", "render"),
    ("mvcap.cli.opensim", "opensim", "command", "opensim"),
    ("mvcap.cli.gait", "gait", "command", "gait"),
]


def _version(value: bool) -> None:
    if value:
        from mvcap import __version__

        typer.echo(f"mvcap {__version__}")
        raise typer.Exit()


def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks for errors."),
) -> None:
    """mvcap: multi-camera markerless motion capture with SMPL bodies."""
    STATE["debug"] = debug


def make_app(only: str | None = None) -> typer.Typer:
    """The ``mvcap`` Typer app with every command, or only the command (or group) named ``only``: a command
    imports its module when registered, so ``mvcap COMMAND ...`` loads that one module (start-up, bench/bench_startup.py)."""
    app = typer.Typer(
        name="mvcap",
        help="Multi-camera video to 3D bodies: per-frame SMPL pose and shape, meshes, overlays and quality figures.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
        rich_markup_mode=None,  # Click's plain help: rich's help formatter costs a third of `mvcap COMMAND --help`
    )
    app.callback()(_main)
    for module, attr, kind, name in _COMMANDS:
        if only is not None and name != only:
            continue
        obj = getattr(importlib.import_module(module), attr)
        if kind == "group":
            app.add_typer(obj, name=name)
        else:
            app.command(name, cls=getattr(obj, "command_class", None))(
                obj
            )  # run, detect, batch: options made from RunConfig
    return app


def _command_of(argv: list[str]) -> str | None:
    """The command name in ``argv`` (the first word that is not an option), when it names one; "" for a bare
    ``--version``; else None (every command: ``mvcap --help`` lists them, a misspelt one gets a suggestion)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    if word is None and "--version" in argv:
        return ""  # no command is needed to print the version
    return word if word in {name for *_, name in _COMMANDS} else None


def _refuse_renamed(argv: list[str], app: typer.Typer) -> None:
    """Raise MvcapInputError (exit 2) when ``argv`` spells a flag the way :data:`mvcap.cli.options.RENAMED` says it
    no longer is, naming the new spelling. Only tokens in option position count: those after the command's name
    and before ``--``, not the value of an option that takes one (``-o --format`` writes to a file named --format)."""
    from mvcap.cli.options import RENAMED

    old_names = {old for renamed in RENAMED.values() for old in renamed}
    if not any(a.partition("=")[0] in old_names for a in argv):
        return  # the usual case: no need to build the click command
    cmd, path, i = typer.main.get_command(app), [], 0
    while i < len(argv):  # the command (and sub-command) names: the words before the first option after them
        word = argv[i]
        i += 1
        if word.startswith("-"):
            continue  # mvcap's own --debug/--version/--help take no value
        sub = getattr(cmd, "commands", {}).get(word)
        if sub is None:
            i -= 1
            break
        cmd, path = sub, path + [word]
        if not hasattr(cmd, "commands"):
            break
    renamed = {**RENAMED.get("", {}), **RENAMED.get(" ".join(path), {})}
    options = [p for p in getattr(cmd, "params", []) if p.param_type_name == "option"]
    takes_value = {o for p in options if not p.is_flag and not p.count for o in p.opts}
    while i < len(argv):
        token = argv[i]
        i += 1
        if token == "--":
            return
        name, has_value, _ = token.partition("=")
        if name in renamed:
            raise MvcapInputError(f"mvcap {' '.join(path)}: {name} is now {renamed[name]}")
        if name in takes_value and not has_value:
            i += 1  # the option's value, whatever it looks like


def __getattr__(name: str):
    if name == "app":  # the whole app (tests drive it with typer's CliRunner)
        return make_app()
    raise AttributeError(f"module 'mvcap.cli.main' has no attribute {name!r}")


def _internal(e: BaseException) -> str:
    message = f"internal error: {type(e).__name__}: {e}"
    if not STATE["debug"]:
        console.print(
            f"[bold red]internal error:[/] {type(e).__name__}: {escape(str(e))} (run with --debug for the traceback)",
            soft_wrap=True,
            markup=True,
        )
    return message


def entry(argv: list[str] | None = None) -> None:
    """Console-script entry point with mvcap's exit-code contract.

    Typer/Click handle usage errors themselves (exit 2) in standalone mode;
    bad input raised by mvcap is one paragraph and exit 2; anything else is an
    internal error, exit 1.
    """
    argv = sys.argv[1:] if argv is None else argv
    set_openmp_wait_policy()  # before any command imports torch
    STATE["debug"] = "--debug" in argv
    message = None  # the error, for --json
    try:
        app = make_app(_command_of(argv))
        _refuse_renamed(argv, app)
        app(args=argv, prog_name="mvcap", standalone_mode=True)
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if code == 130:  # Typer turns Ctrl-C into a silent exit 130
            message = _INTERRUPTED
            console.print(message, soft_wrap=True)
    except MvcapInputError as e:
        if STATE["debug"]:
            console.print_exception()
        message = str(e)
        console.print(f"[bold red]error:[/] {escape(message)}", markup=True, highlight=False, soft_wrap=True)
        code = 2
    except KeyboardInterrupt:
        message = _INTERRUPTED
        console.print(message, soft_wrap=True)
        code = 130
    except OSError as e:
        if STATE["debug"]:
            console.print_exception()
        if e.errno in _ENVIRONMENT_ERRNOS:
            message = f"cannot write or read {e.filename or 'a file'}: {e.strerror or e}"
            console.print(f"[bold red]error:[/] {escape(message)}", markup=True, highlight=False, soft_wrap=True)
            code = 2
        else:
            message = _internal(e)
            code = 1
    except Exception as e:  # noqa: BLE001 - the last line of defence: exit 1
        if STATE["debug"]:
            console.print_exception()
        message = _internal(e)
        code = 1
    if code != 0 and message is not None and "--json" in argv:
        print_json({"ok": False, "exit_code": code, "error": message})
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()

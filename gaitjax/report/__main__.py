"""The command ``python -m gaitjax.report DIR [--no-render] [--variant LABEL=DIR ...]``."""

from __future__ import annotations

import contextlib
import sys
import warnings
from pathlib import Path

import gaitjax.report
from gaitjax.cli.args import OneLineParser, given_path, os_error_line, run_command
from gaitjax.cli.display import choose_gl_for
from gaitjax.errors import GaitjaxError, cli_line
from gaitjax.runs import rundir


def main(argv: list[str] | None = None, prog: str = "python -m gaitjax.report") -> int:
    """Runs the command.

    Args:
        argv: the arguments, ``sys.argv[1:]`` when None.

    Returns:
        The exit status: 0, or 2 when ``DIR`` (or a variant's) holds no finished run, a
        run cannot be read or the runs cannot form one table; bad arguments exit with
        status 2 and one line on stderr.  The report's warnings go to stderr, one line
        each.
    """
    parser = OneLineParser(prog=prog, description=gaitjax.report.__doc__.split("\n")[0])
    parser.add_argument(
        "directory",
        type=given_path,
        help="folder of run directories, at any depth (runs/ of gaitjax.experiment, "
        "<algo>/seed<k>/ of experiments/run.py)",
    )
    parser.add_argument("--no-render", action="store_true", help="skip Figure 3 (needs OpenGL)")
    parser.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="LABEL=DIR",
        help="compare the runs under DIR (made with another setting) with the same "
        "algorithms' runs in DIRECTORY (repeatable)",
    )
    args = parser.parse_args(argv)
    variant_dirs = {}
    for item in args.variant:
        label, sep, folder = item.partition("=")
        if not sep or not label or not folder:
            parser.error(f"--variant takes LABEL=DIR, got {item!r}")
        if "|" in label or not label.isprintable() or label in variant_dirs:
            parser.error(f"--variant label {label!r} is repeated, or holds '|' or a control")
        variant_dirs[label] = Path(folder)
    # The folders are checked before GL is chosen (a probe in a child process, and a
    # line): a mistyped path is refused at once, alone.
    if not rundir.is_run_directory(args.directory):  # a folder inside a run
        try:
            rundir.refuse_run_directory(args.directory, "the report's folder")
        except GaitjaxError as error:
            parser.error(cli_line(error))
    folders = [("DIRECTORY", args.directory)] + [
        (f"--variant {label}", folder) for label, folder in variant_dirs.items()
    ]
    for role, folder in folders:
        if not folder.is_dir():
            parser.error(f"{role} {folder}: no such folder")
        mine, theirs = args.directory.resolve(), folder.resolve()
        if role != "DIRECTORY" and (mine.is_relative_to(theirs) or theirs.is_relative_to(mine)):
            parser.error(
                f"{role} {folder} and the report's folder {args.directory} hold each other's "
                "runs, which would be compared with themselves; give folders side by side"
            )
    if (why := rundir.cannot_write_in(args.directory)) is not None:
        parser.error(f"cannot write the report in {args.directory}: {why}")
    hint = "or give --no-render for everything but Figure 3"
    if not choose_gl_for(parser.prog, render=not args.no_render, hint=hint):
        return 2
    from gaitjax.report.runs import find_runs
    from gaitjax.report.write import report  # imports mujoco: after choose_gl

    # The same run twice (a folder given twice, a link into another folder) would be
    # compared with itself.
    seen: dict[Path, str] = {}
    for role, folder in folders:
        try:
            found = find_runs(folder)[0]
        except (OSError, ValueError):  # a damaged folder: the report below says how
            continue
        for run in found:
            where = Path(run).resolve()
            if seen.setdefault(where, role) != role:
                parser.error(
                    f"{role} and {seen[where]} hold the same run {where}, which would be "
                    "compared with itself; give folders of runs of their own"
                )

    from tqdm import tqdm

    # The reality gap re-simulates each run some 30 times (seconds a run): a bar on a
    # terminal, nothing in a log or a pipe.
    bar = tqdm(
        desc="reality gap", unit="run", disable=not sys.stderr.isatty(), leave=False, delay=1
    )

    def checked(done: int, total: int) -> None:
        bar.total = total
        with contextlib.suppress(OSError, ValueError):  # a full or closed stderr
            bar.update(done - bar.n)

    try:
        with warnings.catch_warnings(record=True) as caught, bar:
            warnings.simplefilter("always", UserWarning)
            written = report(args.directory, not args.no_render, variant_dirs, checked)["written"]
    except (FileNotFoundError, ValueError, GaitjaxError) as error:  # RunError: a ValueError
        print(f"{parser.prog}: error: {cli_line(error)}", file=sys.stderr)
        return 2
    except OSError as error:  # an unwritable folder, a full disk
        print(f"{parser.prog}: error: {os_error_line(error)}", file=sys.stderr)
        return 2
    for warning in caught:
        print(f"{parser.prog}: warning: {warning.message}", file=sys.stderr)
    print((args.directory / "table1.md").read_text(), end="")
    print(f"wrote {', '.join(written)} in {args.directory}")
    return 0


if __name__ == "__main__":
    sys.exit(run_command("python -m gaitjax.report", main))

"""The command line of a run: ``python -m gaitjax.experiment --algo ALGO``.

The run directory (``--out``, default under ``runs/``) receives the files described in
``gaitjax.runs.rundir``; ``--resume DIR`` continues an interrupted run from its last
checkpoint and ends with exactly the result an uninterrupted run would have.  The run
itself is the library function ``gaitjax.runs.loop.run_experiment``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import re
import signal
import sys
import textwrap
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import jax

from gaitjax import config as cfg
from gaitjax.checks import read_number
from gaitjax.cli.args import (
    OneLineParser,
    ascii_int,
    given_path,
    non_negative_int,
    os_error_line,
    positive_int,
    reader_gone,
)
from gaitjax.errors import GaitjaxError, UsageError, cli_line, shell_path
from gaitjax.evolution.registry import ALGORITHMS
from gaitjax.runs import compile_cache as jit_cache
from gaitjax.runs import rundir
from gaitjax.runs.children import PARENT_GONE, stop_with_parent
from gaitjax.runs.loop import Progress, RunResult, Start, run_experiment
from gaitjax.runs.reader import RunDir
from gaitjax.sim.common import BACKENDS

#: The program name of the command when run as a module.
PROG = "python -m gaitjax.experiment"


def keys_help(width: int = 100) -> str:
    """The ``--set`` keys with type, default and meaning, from the config's docstrings."""
    lines = [
        "config keys for --set KEY=VALUE (type, default for gp_coevolution at quick scale;",
        "population sizes follow --algo and --scale: --print-config shows a run's config):",
    ]
    for item in cfg.key_help(cfg.default_config()):
        if item.key in cfg.PRESET_KEYS:
            continue
        value = ",".join(map(str, item.value)) if isinstance(item.value, tuple) else item.value
        lines.append(f"  {item.key} ({item.kind}, {value})")
        lines += textwrap.wrap(
            item.meaning, width, initial_indent=" " * 6, subsequent_indent=" " * 6
        )
    return "\n".join(lines)


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=prog,
        description="Evolve a walking gait for a legged robot (the paper's crab by default)\n"
        "with one of the six algorithms of Cerny & Kubalik (Table 1).",
        epilog=keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--algo", choices=list(ALGORITHMS), help="algorithm (default: gp_coevolution)"
    )
    parser.add_argument("--seed", type=ascii_int, help="random seed (default 0)")
    parser.add_argument(
        "--scale",
        choices=list(cfg.SCALES),
        help="run size, smallest first: smoke (plumbing, well under a minute), quick "
        "(default; medians of 7 to 20 minutes a run here), medium (about 2.5 times quick), "
        "paper (the sizes of section 5.2, some 30 times quick)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        help="physics backend; auto (default) picks MJX where JAX sees an accelerator "
        "(GPU/TPU) and native MuJoCo (mujoco.rollout, faster on a CPU) otherwise",
    )
    parser.add_argument(
        "--out",
        type=given_path,
        help="run directory (default: runs/<algo>-<scale>-seed<seed>-<time>)",
    )
    parser.add_argument("--resume", type=given_path, metavar="DIR", help="continue the run in DIR")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set evolution.population=64 (repeatable)",
    )
    parser.add_argument("--quiet", action="store_true", help="no start-up line or progress bar")
    parser.add_argument(
        "--print-config",
        action="store_true",
        help="print the resolved config (with --resume: the run's) as JSON and exit",
    )
    parser.add_argument(
        "--no-compile-cache",
        action="store_true",
        help=f"do not use JAX's persistent compilation cache (default: on, in "
        f"${jit_cache.VARIABLE} or ~/.cache/gaitjax/jax, a folder per machine; "
        f"{jit_cache.VARIABLE}=off also turns it off)",
    )
    distributed = parser.add_argument_group(
        "multi-host runs (jax.distributed; start the same command on every host)"
    )
    distributed.add_argument(
        "--coordinator", type=host_and_port, metavar="HOST:PORT", help="address of process 0"
    )
    distributed.add_argument(
        "--num-processes", type=positive_int, help="number of processes in all"
    )
    distributed.add_argument(
        "--process-id", type=non_negative_int, help="this process's rank, 0 to N-1"
    )
    return parser


def host_and_port(text: str) -> str:
    """``--coordinator``: HOST:PORT, a host name or address and a port of 1 to 65535.

    Checked here, as JAX's own check is an IndexError, and its service aborts the
    process (SIGABRT) on a port it cannot bind."""
    host, sep, port = text.rpartition(":")
    try:
        number = read_number(port, int) if port.isascii() and port.isdigit() else 0
    except ValueError:
        number = 0
    # A name or IPv4 address of letters, digits, dots and dashes, or an IPv6 address in
    # brackets: anything else (a space, a scheme, a bare IPv6) waits minutes for a
    # coordinator that never answers.
    name = re.fullmatch(r"[A-Za-z0-9.-]+|\[[0-9A-Fa-f:.]+\]", host)
    if not sep or not name or not 1 <= number <= 65535:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not HOST:PORT with a port from 1 to 65535 (e.g. 10.0.0.1:8476, "
            "or [::1]:8476 for an IPv6 address)"
        )
    return text


def join_processes(args: argparse.Namespace) -> None:
    """Joins a multi-process run through ``jax.distributed`` when the flags ask for one."""
    given = [args.coordinator, args.num_processes, args.process_id]
    if all(value is None for value in given):
        return
    if any(value is None for value in given):
        raise UsageError("--coordinator, --num-processes and --process-id go together")
    if args.process_id >= args.num_processes:
        raise UsageError(f"--process-id must lie in 0..{args.num_processes - 1}")
    if jax.config.jax_platforms in (None, "", "cpu") or jax.config.jax_platforms.startswith("cpu"):
        # CPU devices of different processes talk through gloo.
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)


def resolve_config(args: argparse.Namespace) -> cfg.Config:
    """The config the command line asks for (with a resumed run's config as the base)."""
    overrides = cfg.read_settings(args.set)
    for flag, key in (("seed", "seed"), ("backend", "simulation.backend")):
        if getattr(args, flag) is not None and key in overrides:
            raise UsageError(f"give the {flag} once: --{flag} or --set {key}=, not both")
    if args.resume is not None:
        if not os.path.lexists(args.resume / rundir.CONFIG):
            raise UsageError(f"{args.resume} holds no run to resume (no config.json)")
        base = RunDir(args.resume).config
        asked = {
            "algo": args.algo,
            "seed": args.seed,
            "scale": args.scale,
            "simulation.backend": args.backend,
        }
        overrides = {**{k: v for k, v in asked.items() if v is not None}, **overrides}
        presets = {k: overrides.pop(k) for k in cfg.PRESET_KEYS if k in overrides}
        config = cfg.override(base, overrides)
        changed = cfg.differing_keys(cfg.as_dict(base), cfg.as_dict(config))
        changed = sorted({*changed, *(k for k, v in presets.items() if v != getattr(base, k))})
        if changed:
            raise UsageError(
                f"--resume {args.resume}: the run was made with other settings for "
                f"{', '.join(changed)}; resume it without changing them"
            )
        return config
    config = cfg.default_config(
        args.algo or "gp_coevolution", args.scale or "quick", 0 if args.seed is None else args.seed
    )
    if args.backend is not None:
        overrides = {"simulation.backend": args.backend, **overrides}
    return cfg.override(config, overrides)


def unread_settings(config: cfg.Config) -> list[str]:
    """The settings ``config``'s algorithm does not read, a whole section as ``gp.*``."""
    every = cfg.keys(config)
    unread = [key for key in every if not cfg.run_reads(config, key)]
    shown = []
    for key in unread:
        section = key.split(".")[0]
        whole = all(k in unread for k in every if k.startswith(section + "."))
        name = f"{section}.*" if whole else key
        if name not in shown:
            shown.append(name)
    return shown


def _start_line(prog: str, config: cfg.Config, start: Start) -> str:
    """The line a run starts with: where it goes, how big it is, that it compiles."""
    where = (
        f"resuming {start.directory} at step {start.steps_done}"
        if start.steps_done
        else (f"run directory {start.directory}")
    )
    impl = f" ({config.simulation.mjx_impl})" if config.simulation.mjx_impl != "jax" else ""
    return (
        f"{prog}: {config.algo} {config.scale} seed {config.seed}; {where}; backend "
        f"{start.backend}{impl}; {start.total_steps} steps, {start.total_generations} generations, "
        f"{start.planned_simulations:,} simulations planned; compiling..."
    )


def _progress_bar(
    config: cfg.Config, prog: str
) -> tuple[Callable[[Start], None], Callable[[Progress], None], Callable[[], None]]:
    """The progress display: ``started`` when set up, ``update`` after each step, ``close``.

    The first step compiles the whole generation, so its time is said on a line of its
    own, and the bar (its rate counting from there) starts after it.
    """
    from tqdm import tqdm

    bar = None  # made at the first step: a run refused before it shows no empty bar
    clock: list[float] = []

    def started(start: Start) -> None:
        clock.append(time.perf_counter())

    def update(p: Progress) -> None:
        nonlocal bar
        state = (
            f"best {p.best:.3f} block edges, generation {p.generation}/{p.total_generations}, "
            f"{p.simulations:,} sims"
        )
        if bar is not None:
            bar.n = p.step  # steps, not generations: a co-evolution GA phase is a step
            bar.set_postfix_str(state, refresh=p.step < p.total_steps)  # close draws the last
            return
        seconds = time.perf_counter() - clock[0] if clock else float("nan")
        print(f"{prog}: compiled and ran the first step in {seconds:.1f} s", file=sys.stderr)
        # Drawn as it is made; a resumed run's generations so far are not this run's, so
        # the rate counts from here.
        bar = tqdm(
            desc=config.algo,
            unit="step",
            dynamic_ncols=True,
            total=p.total_steps,
            initial=p.step,
            postfix=state,
        )

    def close() -> None:
        if bar is not None:
            bar.close()

    def quietly(show: Callable) -> Callable:
        """``show``, silenced for good once its output fails (stderr on a full disk, a
        closed terminal): the display is no reason to lose a run."""
        broken = []

        def shown(*args) -> None:
            if broken:
                return
            try:
                show(*args)
            except (OSError, ValueError):  # ValueError: a write to a closed file
                broken.append(True)

        return shown

    return quietly(started), quietly(update), quietly(close)


class StopRequest:
    """Turns the first SIGINT, SIGTERM or SIGHUP into a request to stop after the running step.

    The run then checkpoints its last step and returns; raising from the signal handler
    instead could land anywhere, in a checkpoint write or in a callback of JAX's that
    swallows exceptions (printing "Exception ignored in: _xla_gc_callback" and a
    traceback).  So a second signal acts at once without raising: one line, and the
    process exits with status 128 + the signal; the resume continues from the last
    checkpoint that was complete (a save cut short is a temporary folder, removed).
    """

    #: SIGHUP too: a closed terminal or SSH session is the commonest end of a run.
    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self, prog: str = PROG):
        self.signum: int | None = None
        self.prog = prog
        self._previous = {}

    def __enter__(self) -> StopRequest:
        self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        # A grid's death (``stop_with_parent``): one request to stop, however often.
        self._previous[PARENT_GONE] = signal.signal(PARENT_GONE, self._parent_gone)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:
            line = f"{self.prog}: stopped at once by a second signal; --resume continues it\n"
            with contextlib.suppress(OSError):  # a closed or full stderr
                os.write(2, line.encode())
            os._exit(128 + signum)
        self.signum = signum

    def _parent_gone(self, signum, frame) -> None:
        if self.signum is None:  # stopped as by SIGTERM (exit 143), and only once
            self.signum = signal.SIGTERM


def main(argv: Sequence[str] | None = None, prog: str = PROG, again: str | None = None) -> int:
    """Runs the command; returns its exit status (2 for bad input).

    Args:
        argv: the arguments, ``sys.argv[1:]`` when None.
        prog: the command's name in messages.
        again: how to continue an interrupted run, where a command that runs this one
            has its own way (default: ``continue with --resume DIR``).
    """
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    # orbax logs through absl, warnings included, when it lists or cleans checkpoint
    # folders, and a failed background save (a full disk) as errors with tracebacks
    # before it raises the error to the run; the command says what matters in its own
    # words, in one line.  Tasks of such a save that failed alike are logged by asyncio
    # at exit ("Task exception was never retrieved").
    for logger in ("absl", "asyncio"):
        logging.getLogger(logger).setLevel(logging.CRITICAL)
    out: Path | None = None
    with StopRequest(parser.prog) as stop, warnings.catch_warnings():
        stop_with_parent()  # a grid's run: a SIGTERM (so a checkpoint) if the grid dies
        # A run's warnings (a restart, a result set aside) as one line each, named by
        # the command, not Python's two lines of file, line and source.
        warnings.showwarning = lambda message, *_, **__: print(
            f"{parser.prog}: warning: {message}", file=sys.stderr
        )
        try:
            if args.out is not None and args.resume is not None and args.out != args.resume:
                raise UsageError("give either --out or --resume, not both")
            config = resolve_config(args)
            set_unread = [k for k in cfg.read_settings(args.set) if not cfg.run_reads(config, k)]

            def say_unread() -> None:  # once every check passed: a refusal stays one line
                for key in set_unread:
                    warnings.warn(
                        f"{config.algo} does not read {key}: --set {key}= has no effect "
                        "on this run",
                        stacklevel=1,
                    )

            if args.print_config:  # shown without joining a multi-host run
                say_unread()
                print(json.dumps(cfg.as_dict(config), indent=2))
                if unread := unread_settings(config):
                    # On stderr: stdout stays the config.json a run would write.
                    print(
                        f"{parser.prog}: {config.algo} does not read {', '.join(unread)} "
                        "(shown, but unused)",
                        file=sys.stderr,
                    )
                return 0
            if args.num_processes is not None and args.out is None and args.resume is None:
                raise UsageError("a run of several processes needs --out, the folder they share")
            join_processes(args)
            cache = None if args.no_compile_cache else jit_cache.directory()
            jit_cache.enable(cache, parser.prog)
            if args.resume is not None:
                out, resume = args.resume, True
            else:
                out, resume = args.out, False
                if out is None:  # a folder of its own, even beside a run started this second
                    stem = f"{config.algo}-{config.scale}-seed{config.seed}"
                    try:
                        out = rundir.new_folder(Path("runs"), stem)
                    except OSError as error:
                        raise UsageError(
                            f"cannot make a run directory in runs/: {error.strerror or error}"
                        ) from None
            started_bar, show, close = (
                (None, None, lambda: None) if args.quiet else _progress_bar(config, parser.prog)
            )

            def callback(progress: Progress) -> bool:
                if show is not None:
                    show(progress)
                return stop.signum is not None

            started: list[Start] = []  # on_start comes only where steps remain to run

            def announce(start: Start) -> None:
                started.append(start)
                say_unread()
                if not args.quiet:
                    with contextlib.suppress(OSError, ValueError):  # stderr full or closed
                        print(_start_line(parser.prog, config, start), file=sys.stderr, flush=True)
                    started_bar(start)

            try:
                run = _run_recompiling(parser.prog, config, out, resume, callback, announce)
            finally:
                close()
        except GaitjaxError as error:
            print(f"{parser.prog}: error: {cli_line(error)}", file=sys.stderr)
            return 2
        except BrokenPipeError:
            return reader_gone()
        except OSError as error:
            # Whatever the system refused (a full disk, a vanished folder): one line.
            print(f"{parser.prog}: error: {os_error_line(error)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return _interrupted(parser.prog, out, signal.SIGINT, again)
    if not run.finished:
        return _interrupted(parser.prog, out, stop.signum or signal.SIGINT, again)
    result = run.result
    saved = (
        f" ({run.cache.hits:,} of this call's {run.cache.simulations:,} from the simulation cache)"
        # None: the cache is off or the backend has none; no simulations: already done.
        if run.cache is not None and run.cache.simulations
        else ""
    )
    task = config.fitness.task
    print(
        f"{'' if started else 'already finished: '}{result['paper_name']}: best fitness "
        f"{result['fitness']:.3f} ({'distance' if task == 'reach' else task} "
        f"{result['distance']:.3f}, penalty {result['penalty']:.0f}"
        f"{f', extra {extra:.3f}' if (extra := result.get('extra', 0.0)) else ''}) after "
        f"{result['simulations']:,} simulations{saved} in {result['wall_seconds']:.0f} s; "
        f"results in {out}"
    )
    return 0


def _run_recompiling(
    prog: str,
    config: cfg.Config,
    out: Path,
    resume: bool,
    callback: Callable[[Progress], bool],
    on_start: Callable[[Start], None],
) -> RunResult:
    """``run_experiment``; after a failure that followed programs loaded from the
    compilation cache, those entries are discarded and the run resumed once, compiling
    afresh (``jit_cache.discard_loaded``).  The resume ends as an uninterrupted run
    would; a failure that comes again is no cache entry's and is raised."""
    try:
        return run_experiment(config, out, resume=resume, callback=callback, on_start=on_start)
    except (GaitjaxError, OSError):
        raise
    except (AssertionError, RuntimeError) as error:  # what a damaged program raises (XLA's
        # errors are RuntimeErrors); another exception is a bug, no cache entry's
        discarded = jit_cache.discard_loaded()
        if not discarded:
            raise
        print(
            f"{prog}: warning: a program loaded from the compilation cache failed "
            f"({type(error).__name__}); discarded the {discarded} cache entries this run "
            f"loaded, compiling them again",
            file=sys.stderr,
        )
    # The first call may have failed before it wrote config.json: then it starts anew.
    return run_experiment(
        config, out, resume=resume or rundir.holds_run(out), callback=callback, on_start=on_start
    )


def _interrupted(prog: str, out: Path | None, signum: int, again: str | None = None) -> int:
    resumable = out is not None and (out / "config.json").is_file()
    hint = f"; continue with --resume {shell_path(out)}" if resumable else "; nothing was kept"
    hint = f"; {again}" if again is not None and resumable else hint
    print(f"{prog}: interrupted{hint}", file=sys.stderr)
    return 128 + signum

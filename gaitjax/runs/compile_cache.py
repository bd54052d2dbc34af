"""JAX's persistent compilation cache, on by default for gaitjax's commands.

A run's first step compiles the whole generation (ask, physics, tell), which takes
seconds; the cache keeps the compiled programs on disk, so that the next run of the
same shapes loads them instead.  A loaded program is the very executable that was
compiled, so results do not change.  The programs are machine code for this CPU, so
each CPU model and feature set gets its own subfolder (``machine_tag``): a cache in a
home folder shared by different hosts never runs one host's code on another.

A damaged entry can hold a program that loads but fails when it runs (another
program's executable under its name: JAX raises an ``AssertionError`` on its outputs).
``enable`` notes the entries the process loads, so that a command whose run fails
after loading some can ``discard_loaded`` them and run again, compiling afresh.

Commands turn it on (never an import: it is process-wide state) in ``directory()``:
``$GAITJAX_COMPILE_CACHE``, else ``$XDG_CACHE_HOME/gaitjax/jax``, else
``~/.cache/gaitjax/jax``; the variable set to ``off`` (or a command's
``--no-compile-cache``) turns it off.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import logging
import os
import platform
import sys
from pathlib import Path

import jax

from gaitjax.runs import rundir

#: The environment variable naming the cache folder, or ``off``.
VARIABLE = "GAITJAX_COMPILE_CACHE"

#: Programs that compile faster than this (seconds) are not worth a file.
MIN_COMPILE_SECONDS = 0.2


def directory() -> Path | None:
    """The cache folder the environment asks for, or None where it says ``off``."""
    chosen = os.environ.get(VARIABLE, "").strip()
    if chosen.lower() == "off":
        return None
    if chosen:
        return Path(chosen).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "gaitjax" / "jax"


def machine_tag() -> str:
    """A short name for this machine's CPU (model and features) and jaxlib version."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as info:
            # The model and the flags of the first core are the machine's.
            cpu = "".join(
                line for line in info if line.startswith(("model name", "flags", "Features"))
            )[:8192]
    except OSError:
        pass
    try:
        jaxlib = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        jaxlib = "unknown"
    text = f"{platform.machine()}|{cpu}|{jaxlib}"
    return f"{platform.machine()}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"


class _LoadedEntries(logging.Filter):
    """Notes each entry JAX loads from the cache, which it logs at debug level.

    On JAX's compiler logger, set to debug for it: records below the level the logger
    had go no further, so nothing else is logged than before.
    """

    HIT = "Persistent compilation cache hit"

    def __init__(self, shown: int):
        super().__init__()
        self.shown = shown
        self.keys: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        if str(record.msg).startswith(self.HIT) and len(record.args or ()) == 2:
            self.keys.append(str(record.args[1]))
        return record.levelno >= self.shown


#: The logger JAX notes cache hits on, and the filter that notes them (once enabled).
_COMPILER_LOGGER = logging.getLogger("jax._src.compiler")
_loaded: _LoadedEntries | None = None
_folder: Path | None = None


def discard_loaded() -> int:
    """Deletes the cache entries this process loaded and forgets every compiled program,
    so that the next call of each compiles it afresh (and writes a sound entry).

    Returns:
        How many entries were deleted: 0 where none was loaded (a failure then is not
        the cache's).
    """
    if _loaded is None or _folder is None or not _loaded.keys:
        return 0
    keys, _loaded.keys = sorted(set(_loaded.keys)), []
    for key in keys:
        for suffix in ("-cache", "-atime"):  # jax._src.lru_cache's names
            (_folder / f"{key}{suffix}").unlink(missing_ok=True)
    jax.clear_caches()
    return len(keys)


def _remove_unreadable_entries(folder: Path) -> int:
    """Removes the cache's entries that are fifos, devices or sockets, or links (to
    them, or to nothing): JAX would open one and wait for a writer for ever, deaf to
    SIGTERM, or write a program where the link points.  A folder in an entry's place
    JAX reports and compiles afresh.  Returns how many went."""
    removed = 0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for entry in entries:
        if not entry.name.endswith(("-cache", "-atime")):
            continue
        if entry.is_symlink() or rundir.not_a_file(Path(entry.path)) not in (None, "a folder"):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed += 1
    return removed


def enable(folder: Path | None, prog: str) -> Path | None:
    """Turns the cache on in ``folder`` (None: leaves it off); returns the folder used.

    A folder that cannot be made leaves the cache off with a one-line warning on
    stderr: the cache saves time, and a run goes on without it.
    """
    if folder is None:
        return None
    folder = folder / machine_tag()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise PermissionError(13, "Permission denied", str(folder))
    except OSError as error:
        print(
            f"{prog}: warning: compilation cache off, cannot use {str(folder)!r} "
            f"({error.strerror or error})",
            file=sys.stderr,
        )
        return None
    try:
        str(folder).encode("utf-8")  # XLA takes the path as UTF-8 text
    except UnicodeEncodeError:
        print(
            f"{prog}: warning: compilation cache off, its folder's name is not UTF-8 text",
            file=sys.stderr,
        )
        return None
    removed = _remove_unreadable_entries(folder)
    if removed:
        print(
            f"{prog}: warning: removed {removed} compilation cache entries in "
            f"{str(folder)!r} that were no files (a fifo, a device)",
            file=sys.stderr,
        )
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    global _loaded, _folder
    if _loaded is None:
        _loaded = _LoadedEntries(_COMPILER_LOGGER.getEffectiveLevel())
        _COMPILER_LOGGER.addFilter(_loaded)
        _COMPILER_LOGGER.setLevel(min(logging.DEBUG, _COMPILER_LOGGER.getEffectiveLevel()))
    _folder = folder
    return folder

"""A run directory: what an experiment writes, each file written atomically.

    config.json         the resolved config, package versions, backend, replay facts
    history.csv         one row per step of the schedule, appended as the run goes
    result.json         the best gait and its fitness, written at the end
    best_controls.npy   (steps, 12) joint targets of the best gait, start-up included
    best_trajectory.npy (steps, 3) the tracked position of its simulation, metres
    checkpoints/<step>/ orbax checkpoints of the whole evolution state
    .lock               held (``fcntl.flock``) by the process running in the directory

Every file but the history is written to a temporary name and renamed, so a killed
run never leaves a half-written one; the history is appended row by row, and a resumed
run cuts it back to its checkpoint's step (``History``).
"""

from __future__ import annotations

import csv
import errno
import fcntl
import glob
import io
import json
import math
import os
import re
import secrets
import shutil
import stat
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gaitjax.errors import UsageError, shell_path

HISTORY_COLUMNS = (
    "step",
    "phase",
    "generation",
    "simulations",
    "best",
    "batch_best",
    "mean",
    "median",
    "walkers",
    "walkers_mean",
    "diverged",
    "elapsed_s",
)
#: Columns that later code added: a history without them is an older gaitjax's.
ADDED_HISTORY_COLUMNS = ("median", "walkers", "walkers_mean")
#: The most bytes a line of ``history.csv`` takes: its 12 fields are counts, floats in
#: Python's repr (at most 24 characters) and a phase name, about 300 bytes at most.  A
#: file longer than this per step of its run's schedule is refused before it is read.
HISTORY_LINE_BYTES = 512


#: The end of ``write_atomic``'s temporary names, ``.<target>.<8 random>.gaitjax-tmp``:
#: distinctive, so that cleaning up after a kill never takes a user's ``.config.json.swp``.
TEMPORARY_SUFFIX = ".gaitjax-tmp"


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file and a rename.

    A symbolic link is written through (its target replaced, the link kept); a path
    that is no regular file (a device, a fifo, a folder) is refused, since the rename
    would replace it: ``--json /dev/null`` must never replace the machine's /dev/null.

    Raises:
        OSError: ``path`` is no regular file to write, or the system refused.
    """
    path = Path(path)
    if os.path.lexists(path):
        why = not_a_file(path)
        if why not in (None, "missing", "a link to nothing"):
            raise OSError(errno.EINVAL, f"{why}, not a file to write", str(path))
        path = Path(os.path.realpath(path))
    handle, temporary = _create_temporary(path)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


#: The characters of a temporary name's random part, as ``tempfile``'s.
_RANDOM = "abcdefghijklmnopqrstuvwxyz0123456789_"


def _create_temporary(path: Path) -> tuple[int, str]:
    """A new temporary file beside ``path`` (``.<name>.<8 random>.gaitjax-tmp``), open
    for writing.  Made with ``O_EXCL`` and mode 0666, so the process's umask gives it
    the permissions any new file gets (``mkstemp`` would make it private, and reading
    the umask means setting it, for every thread of the process)."""
    for _ in range(100):
        random = "".join(secrets.choice(_RANDOM) for _ in range(8))
        temporary = str(path.parent / f".{path.name}.{random}{TEMPORARY_SUFFIX}")
        try:
            return os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), temporary
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name", str(path.parent))


def write_json(path: Path, value: Any) -> None:
    write_atomic(path, (json.dumps(value, indent=2, allow_nan=False) + "\n").encode())


def write_npy(path: Path, array: np.ndarray) -> None:
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array))
    write_atomic(path, buffer.getvalue())


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())


class History:
    """``history.csv``, one row appended per step (``HISTORY_COLUMNS``).

    Args:
        path: the file.
        upto: None to start a new history; else the step a run resumes from: rows of
            later steps (written after that checkpoint, or cut short by a kill) are
            dropped.
        last: the checkpoint's best fitness, simulations and diverged simulations at
            ``upto``: the row of ``upto`` must hold the first two, and the rows up to it
            sum to the third.
        phases: the run's schedule, one phase per step, which the rows must follow.

    Raises:
        ValueError: resuming and the file lacks a row of a step up to ``upto``, holds a
            row that is no history's, or disagrees with ``last``; nothing is written.
    """

    def __init__(
        self,
        path: Path,
        upto: int | None = None,
        last: tuple[float, int, int] | None = None,
        phases: list[str] | None = None,
    ):
        self.path = Path(path)
        kept: list[list[str]] = []
        if upto is not None:
            # A kill can leave rows after the checkpoint's, never more than the schedule's.
            most = len(phases) if phases is not None else None
            header, *rows = _history_rows(self.path, most) or [[]]
            if tuple(header) == tuple(c for c in HISTORY_COLUMNS if c not in ADDED_HISTORY_COLUMNS):
                raise ValueError(
                    f"{self.path}: written by an older gaitjax, without the columns "
                    f"{', '.join(ADDED_HISTORY_COLUMNS)}; resume it with the gaitjax that "
                    f"started it (its config.json names the commit)"
                )
            if tuple(header) != HISTORY_COLUMNS:
                raise ValueError(f"{self.path}: its header is not {','.join(HISTORY_COLUMNS)}")
            kept = [r for r in rows if len(r) == len(HISTORY_COLUMNS) and _step(r) <= upto]
            if [_step(r) for r in kept] != list(range(1, upto + 1)):
                raise ValueError(f"{self.path}: does not hold the rows of steps 1 to {upto}")
            check_history([dict(zip(HISTORY_COLUMNS, r, strict=True)) for r in kept], self.path)
            if phases is not None and [r[1] for r in kept] != phases[:upto]:
                raise ValueError(f"{self.path}: its phases are not the run's schedule")
            best, simulations, diverged = (
                HISTORY_COLUMNS.index(c) for c in ("best", "simulations", "diverged")
            )
            held = kept and (
                float(kept[-1][best]),
                int(kept[-1][simulations]),
                sum(int(r[diverged]) for r in kept),
            )
            if last is not None and held and held != last:
                raise ValueError(
                    f"{self.path}: its rows up to step {upto} do not match its checkpoint "
                    f"(best, simulations and diverged simulations {held}, against "
                    f"{last}); it was edited"
                )
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(HISTORY_COLUMNS)
        writer.writerows(kept)
        write_atomic(self.path, buffer.getvalue().encode())
        #: elapsed seconds at the last kept row (0 for a new history).
        self.elapsed = float(kept[-1][-1]) if kept else 0.0
        #: the step of the last row written.
        self.last_step = upto or 0
        self._file = open(self.path, "a", newline="")  # noqa: SIM115 - open while the run goes
        self._writer = csv.writer(self._file, lineterminator="\n")

    def append(self, row: list) -> None:
        """Appends a row whose first entry is its step."""
        self._writer.writerow(row)
        self._file.flush()
        self.last_step = int(row[0])

    def sync(self) -> None:
        """Puts the rows so far on disk (before a checkpoint that refers to them)."""
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def check_history(rows: list[dict[str, str]], path: Path) -> None:
    """Raises ValueError unless ``rows`` (dicts by column) read as a run's history.

    Counts are whole numbers in ASCII digits, every fitness value is finite and at
    least 0 (an empty ``walkers_mean`` where no simulation walked), no batch statistic
    is below the batch's best, walkers and diverged simulations fit in the step's
    batch, the best never rises, and simulations grow and the clock never falls.  Rows
    of an older gaitjax lack all of the ``ADDED_HISTORY_COLUMNS``; a row with some of
    them is no history's.
    """
    last = None
    for number, row in enumerate(rows, start=2):  # line numbers: the header is line 1
        added = [c in row and row[c] is not None for c in ADDED_HISTORY_COLUMNS]
        if any(added) and not all(added):
            raise ValueError(
                f"{path}: line {number} has some of the columns "
                f"{', '.join(ADDED_HISTORY_COLUMNS)} but not all"
            )
        try:
            step, generation, simulations, diverged = (
                _count(row[c]) for c in ("step", "generation", "simulations", "diverged")
            )
            walkers = _count(row["walkers"]) if all(added) else 0
            best, batch_best, mean, elapsed = (
                float(row[c]) for c in ("best", "batch_best", "mean", "elapsed_s")
            )
            spread = [mean]
            if all(added):
                spread.append(float(row["median"]))
                if row["walkers_mean"]:
                    spread.append(float(row["walkers_mean"]))
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{path}: line {number} is not a history row") from None
        values = [best, batch_best, *spread]
        if not all(np.isfinite((*values, elapsed))) or elapsed < 0:
            raise ValueError(f"{path}: line {number} holds a non-finite value or time")
        # A float32 mean of equal values may round a last bit below them.
        if min(values) < 0 or min(spread) < batch_best - 1e-5 * max(1.0, batch_best):
            raise ValueError(
                f"{path}: line {number} holds a fitness below 0 or a batch statistic below "
                "the batch's best"
            )
        if not row.get("phase"):
            raise ValueError(f"{path}: line {number} names no phase")
        if all(added) and (walkers == 0) != (row["walkers_mean"] == ""):
            raise ValueError(
                f"{path}: line {number}: walkers_mean must be empty exactly where walkers is 0"
            )
        batch = simulations - (last[1] if last is not None else 0)
        if batch < 1 or walkers + diverged > batch:
            raise ValueError(
                f"{path}: line {number}: its step simulates {batch}, fewer than 1 or than its "
                "walkers and diverged simulations"
            )
        if last is not None and (best > last[0] or elapsed < last[2]):
            raise ValueError(f"{path}: line {number} does not follow from the line before")
        last = (best, simulations, elapsed)


def _count(text: str) -> int:
    """A whole count in ASCII digits ("5_0" and "٣" are no counts)."""
    if not isinstance(text, str) or not text.isascii() or not text.isdigit():
        raise ValueError(text)
    return int(text)


def _step(row: list[str]) -> int:
    try:
        return int(row[0])
    except ValueError:
        return -1


def _history_rows(path: Path, steps: int | None) -> list[list[str]]:
    """``history.csv``'s lines as CSV rows, its header first: the one reader of histories.

    Args:
        path: the file.
        steps: the most steps the run's schedule can list: a file longer than
            ``HISTORY_LINE_BYTES`` per line of them (and the header) is refused before
            it is read, so a huge file costs no memory; None for no bound.

    Raises:
        OSError: it cannot be opened.
        ValueError: it is not a regular file (a device or a fifo in its place, a link
            to /dev/zero, is never read, nor waited on), too long, not UTF-8 or not CSV;
            the message is one line that names it.
    """
    most = None if steps is None else (steps + 1) * HISTORY_LINE_BYTES
    data = read_bytes(
        path,
        most,
        most
        and f"the {most:,} bytes that a history of at most {steps:,} steps (its run's "
        "schedule) can take; not a run's history",
    )
    try:
        return list(csv.reader(io.StringIO(data.decode(), newline="")))
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text (not a run's history)") from None
    except csv.Error as error:  # a field over csv's 128 KiB, a NUL byte
        raise ValueError(f"{path}: not a run's history ({error})") from None


def read_steps(path: Path, columns: int, finite: bool = False) -> np.ndarray:
    """A run's array of one row per control step: ``best_controls.npy`` (12 columns)
    or ``best_trajectory.npy`` (3), at least one row of float32 or float64.

    Args:
        path: the file.
        columns: the columns it must have.
        finite: refuse NaN and infinities (joint targets are finite; the positions of
            diverged physics may be NaN).

    Raises:
        ValueError: the file is missing, unreadable, no regular file, or of another kind
            or shape; the message is one line that names it.
    """
    try:
        with os.fdopen(open_regular(path), "rb") as file:
            array = _read_npy(file, os.fstat(file.fileno()).st_size, path)
    except OSError as error:
        raise ValueError(f"{path}: unreadable ({error.strerror or error})") from None
    if (
        array.dtype not in (np.float32, np.float64)
        or array.ndim != 2
        or not (len(array) >= 1 and array.shape[1] == columns)
    ):
        raise ValueError(
            f"{path}: expected floats shaped (steps, {columns}), got "
            f"{array.dtype}{list(array.shape)}"
        )
    if finite and not np.isfinite(array).all():
        raise ValueError(f"{path}: holds non-finite values; the file is damaged")
    return array


class _RefusedError(ValueError):
    """A file refused by ``_read_npy`` itself, its message complete."""


def _read_npy(file: Any, size: int, path: Path | str) -> np.ndarray:
    """One ``.npy`` array from ``file`` (at its start, ``size`` bytes long).

    Its header is read first: an array that its bytes do not hold exactly (a header
    claiming shape (10**12,) in a file of 100 bytes would make numpy allocate TiBs) or
    one of Python objects (pickles) is refused before any of its data is read.

    Raises:
        ValueError: naming ``path``, in one line.
    """
    start = file.tell()
    try:
        if file.read(4) == b"PK\x03\x04":
            raise _RefusedError(f"{path}: not one array (an .npz archive?)")
        file.seek(start)
        version = np.lib.format.read_magic(file)
        read_header = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }.get(version)
        if read_header is None:
            raise _RefusedError(f"{path}: .npy format {version}, which gaitjax never writes")
        shape, _, dtype = read_header(file)
        data = size - (file.tell() - start)
        if dtype.hasobject:
            raise _RefusedError(f"{path}: holds Python objects (pickled data), never loaded")
        if math.prod(shape) * dtype.itemsize != data:
            raise _RefusedError(
                f"{path}: its header claims {dtype}{list(shape)}, which its {data:,} bytes "
                "of data do not hold; the file is damaged"
            )
        file.seek(start)
        return np.lib.format.read_array(file, allow_pickle=False)
    except _RefusedError:
        raise
    except (ValueError, EOFError, SyntaxError, TypeError) as error:  # EOFError: empty
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ValueError(f"{path}: unreadable ({reason})") from None


def read_npz(path: Path, wanted: dict[str, tuple[tuple[int, ...], np.dtype]]) -> dict:
    """The arrays of an ``.npz`` archive (``best_genome.npz``), which must be ``wanted``:
    exactly those names, each of that shape and dtype.

    Names, shapes and dtypes are checked from the archive's listing and each member's
    ``.npy`` header before any member is read: an extra member of 300 MB, or a zip bomb,
    costs nothing.  A member never yields more than its listed size.

    Raises:
        OSError: it cannot be opened.
        ValueError: anything else, in one line naming ``path``.
    """
    with os.fdopen(open_regular(path), "rb") as file:
        try:
            archive = zipfile.ZipFile(file)
        except zipfile.BadZipFile:
            file.seek(0)
            kind = "one .npy array" if file.read(6) == b"\x93NUMPY" else "no zip archive"
            raise ValueError(f"{path}: not an .npz archive of arrays ({kind})") from None
        with archive:
            listed = {i.filename.removesuffix(".npy"): i for i in archive.infolist()}
            if sorted(listed) != sorted(wanted) or len(listed) != len(archive.infolist()):
                raise ValueError(
                    f"{path}: holds {sorted(n for n in listed)}, expected {sorted(wanted)}"
                )
            arrays = {}
            for name, (shape, dtype) in wanted.items():
                info = listed[name]
                expected = math.prod(shape) * np.dtype(dtype).itemsize
                if info.file_size > expected + 65536:  # a header is far shorter than 64 KiB
                    raise ValueError(
                        f"{path}: {name or 'its array'} takes {info.file_size:,} bytes, "
                        f"{np.dtype(dtype)}{list(shape)} takes {expected:,}"
                    )
                try:
                    with archive.open(info) as member:
                        array = _read_npy(member, info.file_size, f"{path}: {name or 'its array'}")
                except (OSError, zipfile.BadZipFile, RuntimeError) as error:  # CRC, encrypted
                    raise ValueError(f"{path}: {name!r} unreadable ({error})") from None
                if array.shape != tuple(shape) or array.dtype != dtype:
                    raise ValueError(
                        f"{path}: {name or 'its array'} is {array.dtype}{list(array.shape)}, "
                        f"expected {np.dtype(dtype)}{list(shape)}"
                    )
                arrays[name] = array
    return arrays


def read_history(path: Path, steps: int | None = None) -> list[dict[str, str]]:
    """``history.csv``'s rows as dicts by its header's columns (as ``csv.DictReader``).

    Args:
        path: the file.
        steps: the most steps its run's schedule can list (``gaitjax.config.most_steps``):
            a longer file is refused unread; None for no bound (a file this process wrote).

    Raises:
        OSError, ValueError: as ``_history_rows``.
    """
    header, *rows = _history_rows(path, steps) or [[]]
    out = []
    for number, row in enumerate(rows, start=2):  # line numbers: the header is line 1
        if row and len(row) != len(header):  # blank lines are skipped, as csv.DictReader does
            raise ValueError(f"{path}: line {number} has not its header's {len(header)} fields")
        out += [dict(zip(header, row, strict=True))] if row else []
    return out


CONFIG = "config.json"
LOCK = ".lock"
#: The best gait's genome at full precision (``gaitjax.runs.genome``).
GENOME_FILE = "best_genome.npz"
#: What a run writes besides ``config.json``; without a ``config.json`` it is no run's.
RUN_FILES = (
    "checkpoints",
    "history.csv",
    "result.json",
    "best_controls.npy",
    "best_trajectory.npy",
    GENOME_FILE,
)


def cannot_write_in(folder: Path) -> str | None:
    """Why no file can be made in ``folder`` (``Read-only file system``, ``Permission
    denied``, ``No space left on device``), or None where one can: a temporary file of
    ours is made and removed.  For outputs written at the end of a long computation,
    which would otherwise be lost to a folder that refuses them."""
    try:
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=".probe.", suffix=TEMPORARY_SUFFIX)
    except OSError as error:
        return error.strerror or str(error)
    os.close(handle)
    os.unlink(temporary)
    return None


def not_a_file(path: Path) -> str | None:
    """Why ``path`` is no regular file to read, in a few words, or None where it is one:
    ``missing``, ``a folder``, ``a link to nothing``, ``a fifo``, ``a device``."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a link to nothing" if os.path.islink(path) else "missing"
    except OSError as error:  # a loop of links, a folder it may not look into
        return error.strerror or str(error)
    return _kind(mode)


def _kind(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a fifo"
    return "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file"


def open_regular(path: Path, flags: int = os.O_RDONLY) -> int:
    """A file descriptor of ``path``, opened only where it is a regular file.

    The one way gaitjax opens a run's files: a fifo in their place would block a plain
    ``open`` until some writer came (for ever, and deaf to SIGTERM), a device such as
    /dev/zero reads without end.  Checked before opening (opening a device may do
    something) and again on the open file (O_NONBLOCK: a fifo put in its place between
    the two opens at once, or fails, and is refused).

    Args:
        path: the file.
        flags: ``os.open``'s flags (O_CREAT makes a missing file).

    Raises:
        OSError: it cannot be opened (missing, a folder opened for writing, no access).
        ValueError: it is no regular file: "<path> is not a regular file (a fifo)".
    """
    try:
        kind = _kind(os.stat(path).st_mode)
    except FileNotFoundError:
        kind = None  # os.open says so, or makes it
    if kind is None:
        try:
            handle = os.open(path, flags | os.O_NONBLOCK | os.O_NOCTTY, 0o666)
        except OSError as error:
            if error.errno != errno.ENXIO:  # ENXIO: a fifo for writing, with no reader
                raise
            kind = "a fifo"
        else:
            kind = _kind(os.fstat(handle).st_mode)
            if kind is None:
                return handle
            os.close(handle)
    raise ValueError(f"{path} is not a regular file ({kind})")


#: The most bytes of a ``config.json`` or ``result.json``: they take a few KB (a GP
#: gait's formulas at most some tens); a longer one is refused before it is read.
JSON_BYTES = 16 * 2**20


def read_bytes(path: Path, most: int | None, what: str | None = None) -> bytes:
    """A regular file's bytes, refused unread where it is longer than ``most``
    (None: no bound); ``what`` says what it may not be longer than.

    Raises:
        OSError: as ``open_regular``.
        ValueError: it is no regular file, or too long.
    """
    with os.fdopen(open_regular(path), "rb") as file:
        data = file.read() if most is None else file.read(most + 1)  # +1: tells a longer one
    if most is not None and len(data) > most:
        raise ValueError(f"{path}: longer than {what or f'{most:,} bytes'}")
    return data


def read_json(path: Path, most: int = JSON_BYTES) -> Any:
    """The JSON value in ``path`` (a run's ``config.json`` or ``result.json``).

    Raises:
        OSError: it cannot be opened.
        ValueError: it is no regular file, longer than ``most`` bytes, not UTF-8, not
            JSON or nested too deeply for Python (``[`` * 100000); one line naming it.
    """
    data = read_bytes(path, most, f"the {most:,} bytes that a run's JSON file takes at most")
    try:
        return json.loads(data.decode())
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text (not a run's JSON file)") from None
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to read (not a run's JSON file)") from None
    except ValueError as error:  # JSONDecodeError, an integer of over 4300 digits
        reason = str(error).splitlines()[0]
        raise ValueError(f"{path}: not JSON ({reason}; not a run's JSON file)") from None


def check_path(path: Path) -> None:
    """Refuses, before anything is written, a path that a run could not finish in.

    Orbax and XLA take paths as UTF-8 text: a name holding other bytes (``$'x\\xff'``)
    would fail at the first checkpoint, after the run's first files.  A control
    character (a newline) would split every line that names the run.  A link that
    loops (to itself, or a ``checkpoints`` link in a circle) resolves nowhere, and a
    folder above it that is a link to nothing can never be made.

    Raises:
        UsageError: ``path`` is no UTF-8 text, holds a control character, loops, or lies
            below a link to nothing.
    """
    text = os.fspath(path)
    if not _is_utf8(text):
        raise UsageError(
            f"{os.fsencode(path)!r} is not UTF-8 text, which orbax and XLA need; rename it"
        )
    if not text.isprintable():  # C0 and C1 controls, and line separators
        raise UsageError(f"{text!r} holds a control character; give a path without one")
    try:
        Path(path).resolve()
    except (RuntimeError, OSError):  # Python 3.11 raises RuntimeError("Symlink loop ...")
        raise UsageError(f"{path}: a symbolic link that loops; it leads to no folder") from None
    for above in Path(path).parents:
        if os.path.islink(above) and not above.exists():
            raise UsageError(
                f"{above} is a link to {os.readlink(above)}, which does not exist; make that "
                "folder or give another path"
            )


def check_text(settings: dict, where: str = "") -> None:
    """Refuses settings holding text that is not UTF-8 (a ``primitive.source`` path of
    other bytes): orbax writes them into every checkpoint as UTF-8 JSON.

    Raises:
        UsageError: naming the first such key.
    """
    for key, value in settings.items():
        name = f"{where}{key}"
        if isinstance(value, dict):
            check_text(value, f"{name}.")
        elif isinstance(value, str) and not _is_utf8(value):
            raise UsageError(
                f"{name}: {value.encode('utf-8', 'surrogateescape')!r} is not UTF-8 text"
            )


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # surrogates standing for undecodable bytes
        return False
    return True


def holds_run(directory: Path) -> bool:
    """Whether ``directory`` holds a run: its ``config.json``, written first and atomically."""
    return (Path(directory) / CONFIG).is_file()


def enclosing_run(path: Path) -> Path | None:
    """The run directory that ``path`` lies inside (links followed), or None."""
    return next((p for p in Path(path).resolve().parents if is_run_directory(p)), None)


def refuse_run_directory(path: Path, role: str) -> None:
    """Refuses ``path`` as a folder of runs (``role``: what it was given as) where it is
    a run directory or lies inside one: files written there would sit among a run's.

    Raises:
        UsageError: naming the run and the folder that holds it.
    """
    run = Path(path) if is_run_directory(path) else enclosing_run(path)
    if run is not None:
        where = "is the run directory" if run == Path(path) else "lies inside the run directory"
        raise UsageError(
            f"{role} {path} {where} {run}; give the folder that holds runs, such as {run.parent}"
        )


def is_run_directory(directory: Path) -> bool:
    """Whether ``directory`` is a run's (its ``config.json`` and ``history.csv``): a folder
    merely holding some ``config.json`` is not."""
    return holds_run(directory) and (Path(directory) / "history.csv").is_file()


class RunLock:
    """An exclusive OS lock on a run directory, held while a process runs in it.

    ``fcntl.flock`` on ``<directory>/.lock``: the OS drops it when its process dies,
    however it dies, so a killed run never leaves a directory locked.

    Raises:
        UsageError: on entry, when another process holds the lock or the lock file
            cannot be made.
    """

    def __init__(self, directory: Path):
        self.path = Path(directory) / LOCK
        self._file = None

    def __enter__(self) -> RunLock:
        if os.path.islink(self.path):  # it would lock (and make) a file elsewhere
            raise UsageError(
                f"{self.path} is a link to {os.readlink(self.path)}; a run's lock must be "
                "its own file: remove the link"
            )
        try:
            handle = open_regular(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        except OSError as error:
            raise UsageError(
                f"cannot lock the run directory {self.path.parent}: {error.strerror}"
            ) from None
        except ValueError as error:  # a fifo would block the open, for ever
            raise UsageError(f"cannot lock the run directory: {error}") from None
        file = os.fdopen(handle, "a")
        try:
            fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            file.close()
            raise UsageError(
                f"{self.path.parent} is in use by another gaitjax process; wait for it to "
                f"finish, or stop it first"
            ) from None
        self._file = file
        return self

    def check_in_place(self, checkpointed: bool = True) -> None:
        """Raises ``UsageError`` where the run directory was moved, replaced or removed
        since the lock was taken: its path no longer holds this lock file, so whatever
        the run wrote there now would split the run in two folders.

        Args:
            checkpointed: whether the run has saved a checkpoint, which its resume
                continues from (else a resume starts it again).
        """
        held = os.fstat(self._file.fileno())
        try:
            here = os.stat(self.path)
            if (here.st_dev, here.st_ino) == (held.st_dev, held.st_ino):
                return
        except OSError:
            pass
        try:  # Linux names where the open lock file went
            now = Path(os.readlink(f"/proc/self/fd/{self._file.fileno()}")).parent
        except OSError:
            now = None
        where = f" (it is now {now})" if now is not None and now.exists() else ""
        directory = self.path.parent
        if where:
            _gather_strays(directory, now)
        if checkpointed:
            stopped, verb = "it stopped, at its last checkpoint", "continue it"
        else:
            stopped, verb = "it stopped before its first checkpoint", "start it again"
        said = f"the run directory {directory} was moved or removed while the run ran{where}"
        raise UsageError(
            f"{said}; {stopped}: {verb} with resume=True in "
            + (str(now) if where else "its new path"),
            cli=f"{said}; {stopped}: {verb} with --resume "
            + (shell_path(now) if where else "NEW_PATH"),
        )

    def __exit__(self, *exc) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _gather_strays(old: Path, now: Path) -> None:
    """Moves what a checkpoint save wrote at a run directory's old path, after the
    folder was moved during it, into ``damaged_checkpoints/`` at its new path: orbax
    writes by path, so the end of that save made the old path again.  The step is
    incomplete at both places; nothing is deleted.  An old path that holds anything
    else is another folder now, and is left alone."""
    try:
        if sorted(p.name for p in old.iterdir()) != ["checkpoints"]:
            return
        aside = now / "damaged_checkpoints"
        aside.mkdir(exist_ok=True)
        for stray in (old / "checkpoints").iterdir():
            shutil.move(str(stray), unused_path(aside, stray.name))
        (old / "checkpoints").rmdir()
        old.rmdir()
    except OSError:  # gone meanwhile, or not ours to tidy: the error says where the run is
        pass


def in_use(directory: Path) -> bool:
    """Whether some process holds ``directory``'s ``RunLock`` now; the lock file is not
    made where there is none."""
    try:
        handle = open_regular(Path(directory) / LOCK)
    except OSError:  # no lock file: no run ever held it
        return False
    except ValueError:  # a fifo or a device: no run can hold it, and none will start
        return False
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(handle)  # and with it the lock, where this call took it
    return False


def remove_temporaries(directory: Path) -> list[Path]:
    """Deletes the temporary files of atomic writes cut short by a kill; returns them."""
    found = [p for p in Path(directory).glob(f".*{TEMPORARY_SUFFIX}") if _is_temporary(p)]
    for path in found:
        path.unlink(missing_ok=True)
    return found


#: ``write_atomic``'s temporary names of a run's files: ``tempfile`` draws 8 characters.
_TEMPORARY = re.compile(
    rf"\.({'|'.join(map(re.escape, (CONFIG, *RUN_FILES)))})\.[a-z0-9_]{{8}}"
    + re.escape(TEMPORARY_SUFFIX)
)
#: ``set_aside_orphans``'s folders (``unused_path``'s names).
_ORPHANED = re.compile(r"orphaned-\d{8}-\d{6}(-\d+)?")


def _is_temporary(path: Path) -> bool:
    # Only our own: an older gaitjax's ".config.json.<random>" cannot be told from a
    # user's ".config.json.backup01", so it is left alone (and counts as foreign).
    return path.is_file() and _TEMPORARY.fullmatch(path.name) is not None


def remove_killed_staging(directory: Path, prefix: str, ours: Callable[[str], bool]) -> None:
    """Removes the folders that a killed writer left in ``directory``: named as
    ``tempfile.mkdtemp(dir=directory, prefix=prefix)`` names them, and holding nothing
    but regular files whose names ``ours`` accepts.  Any other folder of that prefix is
    someone else's, and is left alone."""
    pattern = re.compile(re.escape(prefix) + r"[a-z0-9_]{8}")
    for folder in Path(directory).glob(f"{glob.escape(prefix)}*"):
        if not pattern.fullmatch(folder.name) or folder.is_symlink() or not folder.is_dir():
            continue
        inside = list(folder.iterdir())
        if all(ours(p.name) and p.is_file() and not p.is_symlink() for p in inside):
            for leftover in inside:
                leftover.unlink()
            folder.rmdir()


def unused_path(directory: Path, stem: str) -> Path:
    """``<directory>/<stem>-<time>``, with a counter where that name is taken."""
    stamp, n = time.strftime("%Y%m%d-%H%M%S"), 0
    while (path := Path(directory) / f"{stem}-{stamp}{f'-{n}' if n else ''}").exists():
        n += 1
    return path


def new_folder(directory: Path, stem: str) -> Path:
    """Makes and returns a new, empty ``<directory>/<stem>-<time>[-n]``: made with an
    exclusive ``mkdir``, so that two processes starting in the same second never get
    the same folder.

    Raises:
        OSError: ``directory`` cannot be made or written.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    Path(directory).mkdir(parents=True, exist_ok=True)
    for n in range(10_000):
        path = Path(directory) / f"{stem}-{stamp}{f'-{n}' if n else ''}"
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(errno.EEXIST, "no unused name", str(Path(directory) / stem))


def read_record(path: Path) -> dict:
    """A run's ``config.json`` record, which holds a ``config`` object.

    Raises:
        UsageError: it cannot be read, or is no run's record.
    """
    try:
        record = read_json(path)
    except OSError as error:
        raise UsageError(f"cannot read {path}: {error.strerror}") from None
    except ValueError as error:
        raise UsageError(str(error)) from None
    if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
        raise UsageError(f"{path}: not a run's config.json (unreadable)")
    return record


def foreign_entries(directory: Path) -> list[str]:
    """What a folder holds that no run of gaitjax wrote there, sorted by name.

    A new run starts only in a new or empty folder, or in one that a start cut short
    left (its run files, lock, temporaries and set-aside ``orphaned-*`` folders):
    ``--out .`` or ``--out /`` must not scatter a run among other files.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    ours = {CONFIG, LOCK, *RUN_FILES}
    return sorted(
        p.name
        for p in directory.iterdir()
        if p.name not in ours
        and not (p.is_dir() and _ORPHANED.fullmatch(p.name))
        and not _is_temporary(p)
    )


def set_aside_orphans(directory: Path) -> Path | None:
    """Moves a run's files that have no ``config.json`` into ``orphaned-<time>/``.

    They are the remains of a start killed before its ``config.json`` was written (or of
    a run whose ``config.json`` was deleted): no run can resume from them, and a new
    run must not mix with them, but nothing is deleted.

    Returns:
        The folder they went to, or None if there were none.
    """
    directory = Path(directory)
    found = [directory / n for n in RUN_FILES if (directory / n).exists()]
    if not found:
        return None
    aside = unused_path(directory, "orphaned")
    aside.mkdir()
    for path in found:
        os.replace(path, aside / path.name)
    return aside

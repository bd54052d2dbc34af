"""Checkpoints of the whole evolution state with orbax, in step-numbered folders.

``checkpoints/<step>/`` holds the state pytree (populations, links, fitness, PRNG
key, counters, best gait) and the run's config, so each folder is self-describing;
the history is the run's ``history.csv`` up to that step.  Saves are synchronous:
``save`` returns once the step is on disk.  (A save takes about 0.1 s a minute; one in
the background would be written by path after the loop went on, so a run folder
moved meanwhile would get the end of it at its old path, and a full disk would be
said a minute late.)  Orbax writes a step into a temporary folder and renames it when
complete, so a killed run never leaves a half-written checkpoint; the last ``keep``
steps stay, so a damaged latest one falls back to the one before.

Orbax notes in each step's ``commit_success.txt`` (``COMMIT_MARKER``) the absolute
path it wrote to.  Only the file's presence means anything to orbax, so a run
directory reads the same wherever it is moved; those notes are orbax's, and are left
as orbax wrote them (the campaign's committed snapshots store them naming the step
alone: ``experiments/campaign.py``).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp

from gaitjax.errors import CheckpointError
from gaitjax.runs.rundir import unused_path

#: The file orbax writes into every finished step's folder.
METADATA = "_CHECKPOINT_METADATA"

#: Orbax's marker of a committed step (and of each of its items).
COMMIT_MARKER = "commit_success.txt"


def step_folders(directory: Path) -> dict[int, bool]:
    """Each step folder in ``directory`` and whether it is complete (holds orbax's
    metadata), read without touching anything."""
    directory = Path(directory)
    if not directory.is_dir():
        return {}
    return {int(p.name): (p / METADATA).exists() for p in directory.iterdir() if p.name.isdigit()}


def finished_steps(directory: Path) -> list[int]:
    """The steps whose checkpoints in ``directory`` are complete."""
    return sorted(step for step, complete in step_folders(directory).items() if complete)


def _system_error(error: Exception) -> OSError | None:
    """The system's refusal inside an error of orbax's writes, or None for another error.

    Orbax's own files fail with a bare ``OSError``; TensorStore's array writes with a
    ``ValueError`` that carries the ``os_error_code`` (a full disk: 28, ENOSPC).
    """
    if isinstance(error, OSError):
        return error
    found = re.search(r"os_error_code='?(\d+)", str(error))
    if isinstance(error, ValueError) and found:
        code = int(found.group(1))
        return OSError(code, os.strerror(code))
    return None


class Checkpointer:
    """Saves and restores ``(state, config)`` by step.

    Args:
        directory: the run's ``checkpoints/`` folder.
        keep: how many of the latest steps to keep.
    """

    def __init__(self, directory: str | Path, keep: int = 2):
        self.directory = Path(directory).resolve()
        if self.directory.exists() and not self.directory.is_dir():
            raise CheckpointError(f"{self.directory} is not a folder")
        # A kill while orbax deletes an old step leaves it half deleted, without the
        # metadata every finished step has; it is set aside once a restore succeeds (a
        # refused resume must leave the directory as it was).
        self._half_deleted = sorted(
            s for s, done in step_folders(self.directory).items() if not done
        )
        options = ocp.CheckpointManagerOptions(
            max_to_keep=keep,
            enable_async_checkpointing=False,
            create=True,
            # A save cut short by a kill leaves a temporary folder: remove it on start.
            cleanup_tmp_directories=True,
        )
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def steps(self) -> list[int]:
        """Saved steps, oldest first."""
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def save(self, step: int, state: Any, config: dict) -> None:
        """Writes step ``step``; it is on disk when this returns.

        Args:
            step: the schedule's step.
            state: the engine's state, a pytree of arrays.
            config: the run's settings, checked on restore.
        """
        with self._writing():
            self._manager.save(
                step,
                args=ocp.args.Composite(
                    state=ocp.args.StandardSave(state),
                    config=ocp.args.JsonSave(config),
                ),
                force=True,
            )

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """Raises what the system refused to orbax's writes (a full disk) as an
        ``OSError`` naming this folder: orbax's own name no path, or one deep inside a
        temporary folder.  A resume continues from the last step that was written."""
        try:
            yield
        except (OSError, ValueError) as error:
            refused = _system_error(error)
            if refused is None:
                raise
            code = refused.errno
            reason = refused.strerror or (os.strerror(code) if code else str(refused))
            raise OSError(code, reason, str(self.directory)) from None

    def wait(self) -> None:
        """Returns when every save started so far is on disk."""
        with self._writing():
            self._manager.wait_until_finished()

    def restore(
        self, template: Any, check: Callable[[dict], None] | None = None
    ) -> tuple[int, Any]:
        """Restores the latest readable step.

        Args:
            template: a state of the right structure (e.g. a fresh ``Engine.init()``), or
                its ``jax.eval_shape``.
            check: called with the config saved beside each step before its state is
                read; it raises to refuse the step (say, for other settings than the
                run's), and that error reaches the caller.

        Returns:
            ``(step, state)``.

        Raises:
            CheckpointError: no step could be read.
        """
        steps = self.steps()
        if not steps:
            raise CheckpointError(f"no checkpoint in {self.directory}")
        damaged: list[int] = []
        renamed: dict[int, int] = {}  # step folder -> the step its state is
        for step in reversed(steps):
            try:
                config = self._manager.restore(
                    step, args=ocp.args.Composite(config=ocp.args.JsonRestore())
                ).config
            except Exception as error:  # noqa: BLE001 - any damage means: try the previous
                self._warn_damaged(step, error)
                damaged.append(step)
                continue
            if check is not None:
                check(config)
            try:
                restored = self._manager.restore(
                    step, args=ocp.args.Composite(state=ocp.args.StandardRestore(template))
                )
            except Exception as error:  # noqa: BLE001
                self._warn_damaged(step, error)
                damaged.append(step)
                continue
            held = getattr(restored.state, "step", None)
            if held is not None and int(held) != step:  # a folder renamed or copied
                renamed[step] = int(held)
                warnings.warn(
                    f"checkpoint {step} in {self.directory} holds the state of step "
                    f"{int(held)} (its folder was renamed or copied); falling back to an "
                    "earlier one",
                    stacklevel=2,
                )
                damaged.append(step)
                continue
            incomplete = [s for s in self._half_deleted if s not in damaged]
            for half in incomplete:  # never moved without a word
                warnings.warn(
                    f"checkpoint {half} in {self.directory} is incomplete (half deleted by a "
                    "kill, or not orbax's); moved to damaged_checkpoints/",
                    stacklevel=2,
                )
            self._set_aside(damaged + incomplete)
            return step, restored.state
        hint = "restore it from a copy of the run, or move it aside to start the run again"
        if renamed:  # the one thing a user can undo: the folder's name
            hint = "; ".join(
                f"name {self.directory / str(s)} {h} again" for s, h in renamed.items()
            )
            hint += ", or restore checkpoints/ from a copy of the run"
        raise CheckpointError(
            f"no readable checkpoint in {self.directory} (tried {steps}"
            f"{', of which ' + str(list(renamed)) + ' hold another step' if renamed else ''}); "
            f"{hint}"
        )

    def _warn_damaged(self, step: int, error: Exception) -> None:
        warnings.warn(
            f"checkpoint {step} in {self.directory} is unreadable "
            f"({type(error).__name__}); falling back to an earlier one",
            stacklevel=3,
        )

    def _set_aside(self, steps: list[int]) -> None:
        """Moves unreadable steps to ``damaged_checkpoints/`` beside ``checkpoints/``, so the
        run can write those steps again and nothing is deleted."""
        if not steps:
            return
        self._move_aside(steps)
        self._manager.reload()

    def _move_aside(self, steps: list[int]) -> None:
        if not steps:
            return
        aside = self.directory.parent / "damaged_checkpoints"
        aside.mkdir(exist_ok=True)
        for step in steps:
            shutil.move(str(self.directory / str(step)), unused_path(aside, str(step)))

    def close(self) -> None:
        """Waits for the saves in flight, then releases orbax's threads."""
        with self._writing():
            self._manager.wait_until_finished()
        self._manager.close()

"""Checkpoints of the whole evolution state with orbax, in step-numbered folders.

``checkpoints/<step>/`` holds the state pytree (populations, links, fitness, PRNG
key, counters, best gait) and the run's config, so each folder is self-describing;
the history is the run's ``history.csv`` up to that step.  Saves are asynchronous:
``save`` returns once the state is copied off the device, and orbax writes it in the
background.  Orbax writes a step into a temporary folder and renames it when
complete, so a killed run never leaves a half-written checkpoint; the last ``keep``
steps stay, so a damaged latest one falls back to the one before.
"""

from __future__ import annotations

import shutil
import time
import warnings
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp


class CheckpointError(RuntimeError):
    """No usable checkpoint; the message is one line for the user."""


class Checkpointer:
    """Saves and restores ``(state, config)`` by step.

    Args:
        directory: the run's ``checkpoints/`` folder.
        keep: how many of the latest steps to keep.
    """

    def __init__(self, directory: str | Path, keep: int = 2):
        self.directory = Path(directory).resolve()
        options = ocp.CheckpointManagerOptions(
            max_to_keep=keep, enable_async_checkpointing=True, create=True
        )
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def steps(self) -> list[int]:
        """Saved steps, oldest first."""
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def save(self, step: int, state: Any, config: dict) -> None:
        """Starts writing step ``step``; it is on disk after ``wait`` or ``close``."""
        self._manager.save(
            step,
            args=ocp.args.Composite(
                state=ocp.args.StandardSave(state), config=ocp.args.JsonSave(config)
            ),
            force=True,
        )

    def wait(self) -> None:
        """Returns when every save started so far is on disk."""
        self._manager.wait_until_finished()

    def restore(self, template: Any) -> tuple[int, Any]:
        """Restores the latest readable step.

        Args:
            template: a state of the right structure (e.g. a fresh ``Engine.init()``), or
                its ``jax.eval_shape``.

        Returns:
            ``(step, state)``.

        Raises:
            CheckpointError: no step could be read.
        """
        steps = self.steps()
        if not steps:
            raise CheckpointError(f"no checkpoint in {self.directory}")
        damaged = []
        for step in reversed(steps):
            try:
                restored = self._manager.restore(
                    step,
                    args=ocp.args.Composite(state=ocp.args.StandardRestore(template)),
                )
            except Exception as error:  # noqa: BLE001 - any damage means: try the previous
                warnings.warn(
                    f"checkpoint {step} in {self.directory} is unreadable "
                    f"({type(error).__name__}); falling back to an earlier one",
                    stacklevel=2,
                )
                damaged.append(step)
                continue
            self._set_aside(damaged)
            return step, restored.state
        raise CheckpointError(f"no readable checkpoint in {self.directory} (tried {steps})")

    def _set_aside(self, steps: list[int]) -> None:
        """Moves unreadable steps to ``damaged_checkpoints/`` beside ``checkpoints/``, so the
        run can write those steps again and nothing is deleted."""
        if not steps:
            return
        aside = self.directory.parent / "damaged_checkpoints"
        aside.mkdir(exist_ok=True)
        for step in steps:
            target = aside / f"{step}-{time.strftime('%Y%m%d-%H%M%S')}"
            shutil.move(str(self.directory / str(step)), target)
        self._manager.reload()

    def close(self) -> None:
        """Waits for the saves in flight, then releases orbax's threads."""
        self._manager.wait_until_finished()
        self._manager.close()

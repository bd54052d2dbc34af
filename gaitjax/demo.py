"""Simulates the hand-written sanity gait and prints where it went: ``python -m gaitjax.demo``."""

from __future__ import annotations

import argparse

import numpy as np

from gaitjax.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot import load_robot
from gaitjax.sanity import sanity_gait
from gaitjax.sim import BACKENDS, SimulationConfig, make_simulator


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m gaitjax.demo", description=__doc__)
    parser.add_argument("--backend", choices=BACKENDS, default="auto")
    args = parser.parse_args(argv)
    fitness_config = FitnessConfig()
    robot = load_robot()
    simulator = make_simulator(robot, SimulationConfig(backend=args.backend))
    times = np.arange(fitness_config.total_steps) / fitness_config.control_hz
    rollout = simulator.rollout(sanity_gait(times)[None])
    fitness = evaluate_fitness(rollout.position, rollout.diverged, fitness_config)
    final = np.asarray(rollout.position[0, -1]) / fitness_config.block_edge
    print(
        f"backend {simulator.name}: the sanity gait ends at x={final[0]:.2f}, y={final[1]:.2f} "
        f"block edges; fitness {float(fitness.total[0]):.2f} (target {fitness_config.target})"
    )


if __name__ == "__main__":
    main()

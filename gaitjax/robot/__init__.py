"""The robot and its task: the MuJoCo model, gait assembly, fitness, tasks, terrain,
staged evaluation and the evaluation rules a run states."""

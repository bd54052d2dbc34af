"""The robot and its task: its spec (legs, joints, sensors) and MuJoCo model, gait
assembly, fitness, tasks, terrain, staged evaluation and the evaluation rules a run
states."""

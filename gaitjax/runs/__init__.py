"""Run directories and what runs them: the run loop, checkpoints, provenance, the
memory estimate, the compilation cache, and the grid (local or on Ray)."""

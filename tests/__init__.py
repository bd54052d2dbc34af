"""The test suite: its folders mirror the package (tests/gp tests gaitjax.gp, and so on)."""

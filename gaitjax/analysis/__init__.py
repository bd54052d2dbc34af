"""What is done with finished runs: replay, the reality-gap check, motion primitives
and navigation."""

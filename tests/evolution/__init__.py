"""Tests of gaitjax.evolution."""

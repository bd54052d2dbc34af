"""Tests of gaitjax.cli."""

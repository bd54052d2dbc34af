"""Tests of gaitjax.algorithms."""

"""Tests of gaitjax.analysis."""

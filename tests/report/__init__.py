"""Tests of gaitjax.report."""

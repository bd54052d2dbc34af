"""Tests of gaitjax.runs."""

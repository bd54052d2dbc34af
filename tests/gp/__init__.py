"""Tests of gaitjax.gp."""

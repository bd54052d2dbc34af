"""Tests of gaitjax.sim."""

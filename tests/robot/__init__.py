"""Tests of gaitjax.robot."""

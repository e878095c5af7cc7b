"""Tests of the C and Python backends."""

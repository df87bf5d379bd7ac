# cython: language_level=3
"""Trivial kernel used to check that the compiled kernels build and load."""

def add(double a, double b):
    return a + b

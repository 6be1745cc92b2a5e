"""Test support: synthetic drives and shared test scenes, for the suite and the benchmarks.

Nothing in the localizer's runtime imports this package.
"""

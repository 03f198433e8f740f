"""Shared test configuration.

Hypothesis runs without per-example deadlines: the suite shares 2 cores with Cycles
renders, and timing is the benchmarks' job, never the tests'.
"""

from hypothesis import settings

settings.register_profile("mrgrid", deadline=None, print_blob=True)
settings.load_profile("mrgrid")

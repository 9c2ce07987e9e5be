"""Benchmarks behind ``avlib bench`` (results land in ``bench/``)."""

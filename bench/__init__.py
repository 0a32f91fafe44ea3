"""Benchmarks of the offline stack: ``bash bench/run.sh`` (or ``python -m bench``) writes docs/performance.md."""

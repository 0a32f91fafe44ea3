"""Offline closed-loop runner, bag tools and command lines of the UUV SIL stack."""

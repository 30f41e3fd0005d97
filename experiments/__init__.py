"""Runnable study experiments: ``python -m experiments.<name> --help``."""

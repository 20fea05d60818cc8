"""Command-line entry points of fst_ros (console scripts in setup.py)."""

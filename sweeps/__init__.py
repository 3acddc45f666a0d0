"""Sweep grid files (YAML), shipped with the package: arrive with issue #6."""

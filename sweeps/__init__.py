"""Sweep grid files (YAML), shipped with the package: `ablate sweep sweeps/<name>.yaml`; comparison files in `compare/`."""

"""Datasets: generation (``ablate data``), HDF5 shards, rendering, and the DataModule."""

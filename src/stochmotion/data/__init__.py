"""Data layer: release readers, preparation and caching, protocols, synthetic data, DataModule."""

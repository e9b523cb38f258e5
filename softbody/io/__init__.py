"""Output: PVD/VTU frame series, CSV tables and summary.json, every file written atomically."""

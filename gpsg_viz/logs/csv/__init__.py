"""Phone CSV exports: the reader, its column roles, its clock, its unit names."""

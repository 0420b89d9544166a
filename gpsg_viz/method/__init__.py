"""The thesis method and our additions, as pure functions over numpy arrays (no viewer here)."""

"""A log's way through the methods: inputs prepared, replay, one-pass sweep, orchestration."""

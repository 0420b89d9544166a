"""A log's way through the methods: its inputs prepared, one replay, the one-pass sweep."""

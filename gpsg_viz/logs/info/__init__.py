"""What `info` says of a log before any replay: its summary, and what its drive reads."""

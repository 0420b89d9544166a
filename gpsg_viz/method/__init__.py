"""The speed methods and their one interface, as pure estimators over per-epoch inputs."""

"""One module per command; gpsg_viz.cli registers them on the app."""

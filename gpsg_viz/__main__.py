from gpsg_viz.cli import main

main()

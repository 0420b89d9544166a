"""A recording in a Jupyter notebook: Rerun's notebook viewer (the rerun-notebook package)."""

from __future__ import annotations

from collections.abc import Callable

from gpsg_viz.errors import GpsgError

DEFAULT_WIDTH = 640  # Rerun's own defaults (rerun.notebook), in pixels
DEFAULT_HEIGHT = 480


def show_rrd(
    make_rrd: Callable[[], bytes], width: int | str | None = None, height: int | str | None = None
) -> None:
    """Display the recording `make_rrd()` returns (an .rrd's bytes; made only once the viewer
    is known to be installed) in the notebook's output. The viewer queues it until its page
    has loaded, so no browser is needed to run the cell."""
    try:
        from IPython.display import display
        from rerun_notebook import Viewer
    except ModuleNotFoundError:
        raise GpsgError(
            "show() needs Rerun's notebook viewer: pip install 'gpsg-viz[notebook]' "
            "(rerun-notebook and ipykernel)"
        ) from None
    viewer = Viewer(
        width=DEFAULT_WIDTH if width is None else width,
        height=DEFAULT_HEIGHT if height is None else height,
    )
    viewer.send_rrd(make_rrd())
    display(viewer)

"""The `cosim` command in a child process, with its report's plots built as always (figure,
axes, every line and label) but not rasterized: each PNG file is ONE_PIXEL_PNG, as under
tests/conftest.py's `unrasterized_plots`, for a test that reads what a report writes:

    python tests/unrasterized_cosim.py CMD ...   (the arguments of `python -m cosim`)

Rasterizing is about 0.4 s a plot: most of the time a small report takes to write.
"""
from one_pixel_png import ONE_PIXEL_PNG   # this file's folder is the first on sys.path

from cosim.cli import main
from cosim.study.output import report_plots

report_plots._png = lambda fig: ONE_PIXEL_PNG

raise SystemExit(main())

"""The subcommands of the ``starvoronoi`` command line, one module each (see ``starvoronoi.cli``)."""

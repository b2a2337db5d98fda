"""Sub-commands of the ``ctma`` command line (see :mod:`ctma.cli`)."""

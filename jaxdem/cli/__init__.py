r"""The command line, `jaxdem` (argparse): `impact`, `sweep`, `vcs`, `calibrate`, `fit`, `compare`
and `reproduce`. It imports the core, never the reverse; its entry point is the one place that
configures the process (`jaxdem.configure`).
"""

from ._main import main as main

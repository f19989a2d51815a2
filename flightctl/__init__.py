"""The controller process: :mod:`flightctl.app` (``hytrack ctl``), flying :mod:`tracking`."""

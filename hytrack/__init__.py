"""hytrack: the command line and the pieces that join the vehicle and the controller."""

__version__ = "0.1.0"

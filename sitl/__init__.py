"""The vehicle: :mod:`sitl.app` (``hytrack sitl``, the process), flying :mod:`plant` (eq. (2)).

Imports nothing from :mod:`flightctl`: the vehicle and the controller only talk over the link.
"""

"""The link: what the vehicle, the controller and the ground stations share on the wire.

MAVLink 2 over loopback UDP, in NED/FRD on the wire (the paper's frames inside, :mod:`base.frames`
the only place the axes flip). The only package that imports pymavlink. Importing it imports
nothing heavy; import the submodules.
"""

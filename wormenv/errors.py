"""Exceptions shared across wormenv."""


class SimulationUnstable(RuntimeError):
    """A numerical blow-up: a state stopped being finite or moved further than the scheme allows.

    Raised by the simulator instead of returning NaN or inf; environments catch it and end the
    episode with ``info["unstable"] = True``.
    """

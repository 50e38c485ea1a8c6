"""Plants the controller runs against over the SOWFA link.

:mod:`robustwf.plant.base` holds the :class:`~robustwf.plant.base.Plant` protocol, the
:class:`~robustwf.plant.base.RunSettings` every plant shares and the state every plant keeps;
:mod:`robustwf.plant.inflow` the seeded inflow and :mod:`robustwf.plant.outputs` the outputs,
the yaw actuator and the time series; :mod:`robustwf.plant.driver` the one driver that steps a
plant against the link; :mod:`robustwf.plant.registry` the registry of plants: the built-in
emulator (:mod:`robustwf.plant.emulator`) and foxes (:mod:`robustwf.plant.foxes_plant`).
"""

"""Seeing a kick: figures (matplotlib, Agg) and browser animations (meshcat).

Nothing here is imported by ``kickocp`` itself, so the solver and the CLI start without
matplotlib or meshcat; each submodule imports its heavy dependency only when used.

* :mod:`.kinematics`: world positions and limb orientations of a saved result (numpy only),
  and the maximal-torus map of thesis Eq. 3.1.
* :mod:`.scene`: the meshcat commands of an animated kick; :mod:`.html` writes them into a
  self-contained page, :mod:`.live` sends them to a meshcat server; :mod:`.moving_target`
  adds a re-planning run's moving target (kickocp replan).
* :mod:`.style`, :mod:`.torus`, :mod:`.figures`: the thesis chapter 3 figures.
"""

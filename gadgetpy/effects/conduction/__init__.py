"""The ``conduction`` effect: thermal conduction (Jubelgas, Springel & Dolag 2004).

- :mod:`.spitzer` — the Spitzer conductivity, the Coulomb logarithm, the electron mean
  free path and saturation, in physical cgs units;
- :mod:`.kernels` — the numba neighbour loops (who takes part, temperature gradients,
  the pairwise heat exchange);
- :mod:`.effect` — the effect: parameters, conductivities of particles, the
  conservative update for individual timesteps and the diffusion timestep.

Nothing heavy is imported here.
"""

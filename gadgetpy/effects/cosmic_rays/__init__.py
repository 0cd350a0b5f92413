"""The ``cosmic_rays`` effect: cosmic-ray protons as a second fluid of the gas (Enßlin,
Pfrommer, Springel & Jubelgas 2007).

- :mod:`.spectrum` — the power-law spectrum: number, energy, pressure, adiabatic index,
  and (C, q) from number and energy;
- :mod:`.losses` — Coulomb and hadronic loss rates, physical cgs;
- :mod:`.effect` — the effect: invariants per particle, the pressure in the SPH forces,
  losses, supernova injection, energies.

Nothing heavy is imported here.
"""

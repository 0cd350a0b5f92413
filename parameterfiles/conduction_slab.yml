# Thermal conduction across a temperature step (JSD04 sec. 4.1; the seed's "thermal
# conduction in a slab"): a hot slab |x - 1/2| < 1/4 (u = 2) in gas of u = 1, density 1,
# at rest in a periodic unit box, with a constant conductivity K = 1 (diffusivity
# D = K / rho = 1). The energy spreads as the erf profiles of width sqrt(4 D t)
# (gadgetpy.ics.conduction_slab.slab_solution): at t = 0.005 the width is 0.14, and
# sound (c = 0.9) crosses only 0.005 meanwhile, so the gas stays put. Unit-free.
ICGenerator: conduction_slab
GridSize: 32
SlabDensity: 1.0
SlabColdEnergy: 1.0
SlabHotEnergy: 2.0

Physics: [hydro, conduction]
ConductionConductivity: constant
ConductionCoefficient: 1.0
ConductionTimestepFactor: 0.1

Periodic: true
BoxSize: 1.0
UnitLength_in_cm: 1.0
UnitMass_in_g: 1.0
UnitVelocity_in_cm_per_s: 1.0

TimeBegin: 0.0
TimeMax: 0.005
MaxSizeTimestep: 0.001
DesNumNgb: 64

OutputDir: ./output_conduction_slab
TimeOfFirstSnapshot: 0.0
TimeBetSnapshot: 0.0025

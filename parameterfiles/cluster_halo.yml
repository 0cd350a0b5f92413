# An isolated hot cluster-like halo for the conduction scene (the seed's "thermal
# conduction near the Spitzer value strongly affects rich clusters"; scripts/conduction_halo.py):
# dark matter and gas in one NFW profile (M200 = 1e15 Msun/h, c = 5, 15 % gas), the gas
# in hydrostatic equilibrium without rotation (rotating_halo with spin 0); adiabatic
# (no cooling), so that only conduction changes the gas's temperature profile.
# scripts/conduction_halo.py runs it with and without conduction, and a poor group
# (HaloM200 = 1e13, c = 8) beside it.
ICGenerator: rotating_halo
HaloM200: 1.0e15                # Msun/h
HaloConcentration: 5.0
HaloSpinParameter: 0.0
HaloGasFraction: 0.15
NumHaloParticles: 10000
NumGasParticles: 10000
Seed: 7

Physics: [gravity, hydro]
# with conduction at the Spitzer value (the seed's cluster with conduction):
#   --set "Physics=[gravity, hydro, conduction]" --set ConductionEfficiency=1

Periodic: false
HubbleParam: 0.7
UnitLength_in_cm: 3.085678e21   # kpc/h
UnitMass_in_g: 1.989e43         # 1e10 Msun/h
UnitVelocity_in_cm_per_s: 1.0e5 # km/s

TimeBegin: 0.0
TimeMax: 1.0                    # internal time units of 0.978 Gyr/h: 1.4 Gyr
MaxSizeTimestep: 0.01
TimeOfFirstSnapshot: 0.0
TimeBetSnapshot: 0.25
TimeBetStatistics: 0.05

DesNumNgb: 64
ArtBulkViscConst: 1.0
CourantFac: 0.15
ErrTolIntAccuracy: 0.025
TypeOfOpeningCriterion: 1
ErrTolForceAcc: 0.005

# Plummer-equivalent softening (kpc/h): R200 / 180 for the cluster's R200 = 1626 kpc/h
SofteningComovingClass0: 9.0
SofteningClassOfPartType0: 0
SofteningClassOfPartType1: 0

OutputDir: ./output_cluster_halo

"""The snapshot field tables: dataset names, their units, which particle types carry them.

Units are GADGET-4's (``snap_io.cc``; AREPO's for MagneticField): a dataset's value
in cgs is ``value * L^l M^m V^v * a^a_scaling * h^h_scaling`` with the exponents of
:class:`FieldUnits`, written as the attributes ``length_scaling``,
``mass_scaling``, ``velocity_scaling``, ``a_scaling``, ``h_scaling`` and
``to_cgs`` (see ``reference/gadget4_snapshot_layout.txt``). That table is the file
format's, so it lists every field GADGET-4 writes, whichever part of gadgetpy
produces it.

Which fields a run writes and reads back is declared by the part that owns them:
the core gas fields below (:data:`CORE_FIELDS`), and each effect's
``snapshot_fields`` (see :mod:`gadgetpy.effects.base`). A :class:`SnapshotField`
names the dataset, the particle field it comes from and the particle types that
carry it; fields marked ``read_from_ics`` are taken from initial conditions that
have them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..units import Units

# GADGET-4's constants (src/data/constants.h), used for the one field it stores
# in fixed physical units rather than internal ones (StarFormationRate, Msun/yr).
SOLAR_MASS = 1.989e33
SEC_PER_YEAR = 3.15576e7


class FieldUnits(NamedTuple):
    """Exponents of a field's unit: value_cgs = value * L^l M^m V^v * a^a_scaling * h^h_scaling."""

    length_scaling: float
    mass_scaling: float
    velocity_scaling: float
    a_scaling: float
    h_scaling: float


#: GADGET-4 dataset name -> unit exponents, as GADGET-4 (snap_io.cc) and, for
#: MagneticField, AREPO write them. ``None``: a field GADGET-4 writes without
#: unit attributes (IDs, dimensionless fields, and fields whose unit depends on
#: the integration mode, such as TimeStep). The a/h exponents are those of a
#: comoving run; a non-comoving run writes 0 for both, as GADGET-4 does.
#: A field name not listed here is written without unit attributes.
FIELD_UNITS: dict[str, FieldUnits | None] = {
    "Coordinates": FieldUnits(1, 0, 0, 1, -1),
    "Velocities": FieldUnits(0, 0, 1, 0.5, 0),  # GADGET's sqrt(a) dx/dt in comoving runs
    "ParticleIDs": None,
    "Masses": FieldUnits(0, 1, 0, 0, -1),
    "InternalEnergy": FieldUnits(0, 0, 2, 0, 0),
    "Density": FieldUnits(-3, 1, 0, -3, 2),
    "SmoothingLength": FieldUnits(1, 0, 0, 1, -1),
    "Potential": FieldUnits(0, 0, 2, -1, 0),
    "Acceleration": FieldUnits(-1, 0, 2, -2, 1),
    "StarFormationRate": FieldUnits(-1, 1, 1, 0, 0),  # stored in Msun/yr, see FILE_UNIT_CGS
    "MagneticField": FieldUnits(-1.5, 0.5, 1, -2, 1),  # AREPO's convention
    "BH_Mass": FieldUnits(0, 1, 0, 0, -1),
    "Metallicity": None,
    "ElectronAbundance": None,
    "NeutralHydrogenAbundance": None,
    "Entropy": None,
    "RateOfChangeOfEntropy": None,
    "TimeStep": None,
    "TimeStepHydro": None,
    "StellarFormationTime": None,
    "HydroAcceleration": None,
    "VelocityDivergence": None,
    "VelocityCurl": None,
    "CoolingHeatingEnergy": None,
    "MachNumber": None,
    "EnergyDissipationRate": FieldUnits(-1, 1, 3, 0, 0),  # physical energy / time
    "CosmicRayPressure": FieldUnits(-3, 1, 2, 0, 2),  # physical
    "CosmicRaySpecificEnergy": FieldUnits(0, 0, 2, 0, 0),  # as InternalEnergy
    "CR_C0": None,  # cm^-3 (physical density in internal units)^(-(alpha+2)/3)
    "CR_q0": None,
    "CoolingTime": FieldUnits(1, 0, -1, 0, -1),  # internal time L/V (h^-1 in comoving runs)
}

#: Fields that GADGET-4 stores in a fixed physical unit instead of internal
#: units: name -> that unit in cgs (written as ``to_cgs``). The writer converts from
#: internal units and the readers convert back, so callers always see internal
#: units while GADGET-4 scripts read Msun/yr.
FILE_UNIT_CGS: dict[str, float] = {
    "StarFormationRate": SOLAR_MASS / SEC_PER_YEAR,
}

#: GADGET's default units, used to interpret a file whose /Parameters does not say.
DEFAULT_UNITS = Units(3.085678e21, 1.989e43, 1.0e5)


def internal_unit_cgs(name: str, units: Units) -> float | None:
    """cgs value of one internal unit of field ``name`` (a = h = 1), None if it has none."""
    exps = FIELD_UNITS.get(name)
    if exps is None:
        return None
    return cgs_of(exps, units)


def cgs_of(exps: FieldUnits, units: Units) -> float:
    """cgs value of one internal unit with exponents ``exps`` (a = h = 1)."""
    return (units.length_cm ** exps.length_scaling * units.mass_g ** exps.mass_scaling
            * units.velocity_cm_s ** exps.velocity_scaling)


def file_factor(name: str, units: Units) -> float:
    """Factor from internal units to the unit the file stores ``name`` in (1 for most fields)."""
    if name in FILE_UNIT_CGS:
        return internal_unit_cgs(name, units) / FILE_UNIT_CGS[name]
    return 1.0


def scaling_attributes(exps: FieldUnits, to_cgs: float, comoving: bool) -> dict[str, np.float64]:
    """GADGET-4's unit attributes of a dataset with exponents ``exps``; a non-comoving run
    writes zero a and h exponents, as GADGET-4 does."""
    return {
        "a_scaling": np.float64(exps.a_scaling if comoving else 0.0),
        "h_scaling": np.float64(exps.h_scaling if comoving else 0.0),
        "length_scaling": np.float64(exps.length_scaling),
        "mass_scaling": np.float64(exps.mass_scaling),
        "velocity_scaling": np.float64(exps.velocity_scaling),
        "to_cgs": np.float64(to_cgs),
    }


def unit_attributes(name: str, units: Units, comoving: bool) -> dict[str, np.float64]:
    """The unit attributes GADGET-4 puts on dataset ``name`` ({} for a field without units)."""
    exps = FIELD_UNITS.get(name)
    if exps is None:
        return {}
    return scaling_attributes(exps, FILE_UNIT_CGS.get(name, cgs_of(exps, units)), comoving)


@dataclass(frozen=True)
class SnapshotField:
    """A dataset a run writes for some particle types, and where it lives in the store.

    ``particle_field`` is the :class:`~gadgetpy.particles.Particles` field it is
    read into (from initial conditions that carry it, if ``read_from_ics``) and, by
    default, written from; ``ptypes`` are the particle types that carry it.
    """

    name: str
    particle_field: str
    ptypes: tuple = (0,)
    read_from_ics: bool = True
    components: int = 1

    @property
    def units(self) -> FieldUnits | None:
        return FIELD_UNITS.get(self.name)


#: the gas fields of the core SPH solver that initial conditions may carry
CORE_FIELDS = (
    SnapshotField("InternalEnergy", "internal_energy"),
    SnapshotField("SmoothingLength", "smoothing_length"),
    SnapshotField("Density", "density"),
)

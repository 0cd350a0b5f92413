"""The effects a scene can name in ``Physics``.

One line per effect: its name, the module that implements it (imported only when a
scene names the effect) and a line of summary. A module is an effect when it defines
``EFFECT`` (a subclass of :class:`gadgetpy.effects.base.Effect`) and ``PARAMETERS``
(its keys, see :mod:`gadgetpy.config.param`). Adding an effect is writing its module
and one line here. ``hydro`` and ``gravity`` are the core solvers: they have no
module here. An entry without a module is an effect gadgetpy does not have yet.

The order of the lines is the order in which the step calls the effects' hooks
(GADGET-4's: cooling before star formation, star formation before winds).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

CORE = ("hydro", "gravity")


@dataclass(frozen=True)
class EffectEntry:
    name: str
    module: str | None  # implementation module; None for the core solvers and missing effects
    summary: str

    @property
    def available(self) -> bool:
        return self.name in CORE or self.module is not None


EFFECTS = {e.name: e for e in [
    EffectEntry("hydro", None, "SPH in the fully conservative entropy formulation"),
    EffectEntry("gravity", None, "self-gravity: tree, PM and TreePM"),
    EffectEntry("cooling", "gadgetpy.effects.cooling.effect",
                "radiative cooling of primordial gas in a UV background"),
    EffectEntry("star_formation", "gadgetpy.effects.star_formation.effect",
                "multiphase star formation (Springel & Hernquist 2003)"),
    EffectEntry("winds", "gadgetpy.effects.winds", "galactic winds (Springel & Hernquist 2003)"),
    EffectEntry("metals", "gadgetpy.effects.metals",
                "metal enrichment by instantaneous recycling"),
    EffectEntry("conduction", "gadgetpy.effects.conduction.effect",
                "thermal conduction (Jubelgas, Springel & Dolag 2004)"),
    EffectEntry("shock_finder", "gadgetpy.effects.shock_finder",
                "on-the-fly shock finder (Pfrommer et al. 2006)"),
    EffectEntry("cosmic_rays", "gadgetpy.effects.cosmic_rays.effect",
                "cosmic rays (Ensslin, Pfrommer, Springel & Jubelgas 2007)"),
    EffectEntry("magnetic_fields", None, "SPH magnetohydrodynamics"),
    EffectEntry("sinks", "gadgetpy.effects.sinks",
                "sink particles: cold dense gas becomes collisionless"),
]}

#: the names a scene may list in Physics (the registry's, in its order)
EFFECT_NAMES = tuple(EFFECTS)


def is_effect_name(name) -> bool:
    """True for a name of the registry (read at call time, so that a test may register one)."""
    return name in EFFECTS


def unavailable(physics) -> list[str]:
    """The names in ``physics`` that gadgetpy does not implement yet."""
    return [name for name in physics if not EFFECTS[name].available]


def effect_modules(physics) -> list:
    """The modules of the effects named in ``physics`` (not the core solvers), imported
    now, in the registry's order."""
    named = set(physics)
    return [importlib.import_module(e.module) for e in EFFECTS.values()
            if e.name in named and e.module is not None]


def effect_pair_terms(physics) -> tuple:
    """The pair terms (:class:`gadgetpy.hydro.pair_terms.PairTerms`) the effects named in
    ``physics`` add to the SPH force loop, in the registry's order."""
    return tuple(module.EFFECT.pair_terms for module in effect_modules(physics)
                 if module.EFFECT.pair_terms is not None)


def effect_decoupling_field(physics):
    """The gas field that marks particles decoupled from hydrodynamics, if an effect named
    in ``physics`` has one (at most one effect may)."""
    fields = [module.EFFECT.decouples_from_hydro for module in effect_modules(physics)
              if module.EFFECT.decouples_from_hydro is not None]
    if len(fields) > 1:
        raise ValueError(f"effects decouple particles from hydrodynamics by {fields}: at most "
                         "one may")
    return fields[0] if fields else None

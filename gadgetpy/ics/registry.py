"""The built-in initial-condition generators (``ICGenerator`` in a parameter file).

Each module declares its parameters in ``PARAMETERS`` and provides
``generate(params) -> (Particles, header)``; it is imported only when named.
"""

GENERATORS = {
    "sedov": "gadgetpy.ics.sedov",
    "sod": "gadgetpy.ics.sod",
    "evrard": "gadgetpy.ics.evrard",
    "plummer": "gadgetpy.ics.plummer",
    "cosmological": "gadgetpy.ics.cosmological",
    "clustered_box": "gadgetpy.ics.clustered_box",
    "zeldovich_pancake": "gadgetpy.ics.zeldovich_pancake",
    "noh": "gadgetpy.ics.noh",
    "shock_cloud": "gadgetpy.ics.shock_cloud",
    "cold_collapse": "gadgetpy.ics.cold_collapse",
    "uniform_box": "gadgetpy.ics.uniform_box",
    "conduction_slab": "gadgetpy.ics.conduction_slab",
    "cooling_sphere": "gadgetpy.ics.cooling_sphere",
    "disk_galaxy": "gadgetpy.ics.disk_galaxy",
    "rotating_halo": "gadgetpy.ics.rotating_halo",
}

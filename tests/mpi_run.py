"""Run a scene (on however many ranks this was started with) and save the final state
of all particles, sorted by ID, as OutputDir/final.npz (used by tests/test_mpi.py).

    mpiexec -n N python tests/mpi_run.py SCENE OUTPUT_DIR "dict(Key=value, ...)"
"""

import sys, numpy as np
from gadgetpy.run import simulate
from gadgetpy.parallel.comm import world
c=world()
out=sys.argv[2]
sim=simulate(sys.argv[1], OutputDir=out, OverwriteOutput=True, **eval(sys.argv[3]))
p=sim.p; g=p.ngas
data={"ids":p.ids.copy(),"pos":p.pos.copy(),"vel":p.vel.copy(),"mass":p.mass.copy()}
gas={"gids":p.ids[:g].copy()}
if g: gas.update(rho=p.density.copy(), h=p.smoothing_length.copy(), u=sim.hydro.internal_energy(p))
if g and p.has("mach_number"): gas.update(mach=p.mach_number.copy())
allp=c.mpi.gather((data,gas),root=0) if c.size>1 else [(data,gas)]
if c.rank==0:
    m={k:np.concatenate([d[0][k] for d in allp]) for k in allp[0][0]}
    o=np.argsort(m["ids"]); res={k:v[o] for k,v in m.items()}
    mg={k:np.concatenate([d[1][k] for d in allp if k in d[1]]) for k in allp[0][1]}
    if len(mg)>1:
        og=np.argsort(mg["gids"]); res.update({k:v[og] for k,v in mg.items() if k!="gids"})
    np.savez(out+"/final.npz", **res)
    print("steps", sim.step_count, "N", len(o))

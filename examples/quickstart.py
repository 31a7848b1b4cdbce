"""The Python API in a few lines: build a scene from a dict, run it, look at the arrays."""

from __future__ import annotations

import numpy as np

import sandstir

scene = {
    "particles": {"count": 1000},
    "flow": {"kind": "sine", "alpha": 1.0, "period": 1.0},
    "drag": {"tau": 0.05},
    "collisions": {"model": "paper", "tau_c": 0.05, "restitution": 0.8},
    "run": {"t_end": 5.0, "seed": 7},
}
sim = sandstir.Simulation(scene)
print(sim)

energies: list[float] = []
sim.run(callback=lambda s: energies.append(s.energy), every=1.0)
print("E at t = 1, 2, ...:", np.round(energies, 4))

# Views of the engine's memory, in slot order; ids tell which particle is in each slot.
order = np.argsort(sim.ids)
x_by_particle = sim.x[order]
print("first particles' x:", np.round(x_by_particle[:5], 4))
print(sim.dispersion())

# Tracers in the same flow: the Lyapunov exponent of the flow (1 / time units).
lam, err = sandstir.lyapunov(scene, drag__tau=0.0, particles=20, periods=20)
print(f"tracer Lyapunov exponent: {lam:.3f} +- {err:.3f}")

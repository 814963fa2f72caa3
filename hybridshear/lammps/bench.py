"""LAMMPS against EDMD: CPU seconds per unit strain of the same sheared scene, and their ratio.

The scene is the hard-sphere-limit one (sheared φ = 0.5, e_n = 0.9, smooth, N = 4000, FCC start):
LAMMPS soft spheres at stiffness ``--stiffness`` (default k = 10⁶, t_c/dt = 50) against the
event-driven engine.  Both are timed in this one run, ``--repeats`` times each, interleaved, and
the medians are printed.

* LAMMPS: one run of ``--equilibrate-strain`` + ``--strain`` per repeat; the CPU seconds per strain
  of its production phase (the run's own ``cost.cpu_s_per_strain``: the child's CPU time split
  between the phases by their LAMMPS loop times, so set-up is not counted) and of its
  equilibration (``cpu_s_per_strain_dynamics``: the dynamics without the every-step sampling).
* EDMD: one run warmed up ``--warm`` collisions per particle, then ``--repeats`` stretches of about
  ``--edmd-strain`` strain each; CPU seconds of this process over the strain γ̇ Δt done.

The ratio LAMMPS/EDMD is the cost of the soft-sphere route to a hard-sphere answer.
"""
from __future__ import annotations

import json
import statistics
import time


def add_arguments(p) -> None:
    p.add_argument("--stiffness", type=float, default=1e6, help="LAMMPS k_n (default 1e6)")
    p.add_argument("--n-particles", dest="n", type=int, default=4000, help="N = 4k^3 (4000)")
    p.add_argument("--phi", type=float, default=0.5)
    p.add_argument("--e-n", dest="e_n", type=float, default=0.9)
    p.add_argument("--strain", type=float, default=1.0,
                   help="LAMMPS production strain per repeat (default 1)")
    p.add_argument("--equilibrate-strain", dest="eq_strain", type=float, default=0.5,
                   help="LAMMPS equilibration strain per repeat (default 0.5)")
    p.add_argument("--warm", type=float, default=200.0,
                   help="EDMD warm-up, collisions per particle (default 200)")
    p.add_argument("--edmd-strain", dest="edmd_strain", type=float, default=10.0,
                   help="EDMD strain per timed stretch (default 10)")
    p.add_argument("--repeats", type=int, default=3, help="repeats, the medians are printed")
    p.add_argument("--json", dest="json_path", default=None, help="also write the numbers here")


class _EDMDClock:
    """A warmed-up EDMD run timed stretch by stretch: CPU seconds per unit strain."""

    def __init__(self, scene, warm: float) -> None:
        from hybridshear.edmd.simulation import Simulation
        self.sim = Simulation(scene)
        self.gdot = scene.shear_rate
        n = scene.n_particles
        t0, c0 = self.sim.time, self.sim.collisions
        self.sim.advance_collisions(max(1, int(warm * n / 2)))
        # collisions per unit strain, for sizing the stretches
        self.per_strain = (self.sim.collisions - c0) / max(self.gdot * (self.sim.time - t0),
                                                           1e-12)

    def stretch(self, strain: float) -> dict:
        sim = self.sim
        t0, c0 = sim.time, sim.collisions
        cpu0, wall0 = time.process_time(), time.perf_counter()
        sim.advance_collisions(max(1, int(strain * self.per_strain)))
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        done = self.gdot * (sim.time - t0)
        return {"strain": done, "cpu_s_per_strain": cpu / done, "wall_s_per_strain": wall / done,
                "collisions_per_cpu_s": (sim.collisions - c0) / max(cpu, 1e-9)}


def _lammps_once(ns, seed: int) -> dict:
    from hybridshear.lammps.runner import LammpsRun
    from hybridshear.lammps.scene import LammpsScene
    scene = LammpsScene(phi=ns.phi, e_n=ns.e_n, n_particles=ns.n, stiffness=ns.stiffness,
                        equilibrate_strain=ns.eq_strain, produce_strain=ns.strain, n_blocks=2,
                        seed=seed)
    doc = LammpsRun(scene, progress=False).run()
    if doc["status"] == "failed":
        raise RuntimeError(f"LAMMPS run failed: {doc.get('reason')}")
    c = doc["cost"]
    return {"cpu_s_per_strain": c["cpu_s_per_strain"],
            "cpu_s_per_strain_dynamics": c["cpu_s_per_strain_dynamics"],
            "wall_s_per_strain": c["wall_s_per_strain"], "cpu_s": c["cpu_s"],
            "ns_per_atom_step": c["ns_per_atom_step"], "steps": c["steps"]}


def main(ns) -> int:
    from hybridshear.errors import InputError
    from hybridshear.scene import Scene
    if ns.repeats < 1:
        raise InputError(f"--repeats={ns.repeats} is invalid: allowed an integer >= 1")
    from hybridshear.bench import check_bench_paths, number
    # (nan and inf passed the comparisons and ended in a ValueError traceback)
    for flag, val in (("--strain", ns.strain), ("--edmd-strain", ns.edmd_strain),
                      ("--equilibrate-strain", ns.eq_strain)):
        number(flag, val)
    number("--warm", ns.warm, zero_ok=True)
    check_bench_paths(ns.json_path, {})
    # the scene checks (N = 4k³, φ, e_n ranges) raise their own one-line errors
    edmd_scene = Scene(phi=ns.phi, e_n=ns.e_n, e_t=-1.0, shear_rate=1.0, n_particles=ns.n, seed=1)
    print(f"LAMMPS k = {ns.stiffness:g} vs EDMD: sheared phi = {ns.phi}, e_n = {ns.e_n}, smooth, "
          f"N = {ns.n}; median of {ns.repeats} (CPU seconds per unit strain)", flush=True)
    clock = _EDMDClock(edmd_scene, ns.warm)
    lam, edm = [], []
    for r in range(ns.repeats):
        lam.append(_lammps_once(ns, seed=r + 1))
        edm.append(clock.stretch(ns.edmd_strain))
        print(f"  repeat {r + 1}: LAMMPS {lam[-1]['cpu_s_per_strain']:.3g} CPU s/strain "
              f"(dynamics {lam[-1]['cpu_s_per_strain_dynamics']:.3g}), EDMD "
              f"{edm[-1]['cpu_s_per_strain']:.3g} CPU s/strain", flush=True)

    def med(rows, k):
        return statistics.median(x[k] for x in rows)

    out = {"scene": {"phi": ns.phi, "e_n": ns.e_n, "n_particles": ns.n,
                     "stiffness": ns.stiffness},
           "lammps_cpu_s_per_strain": med(lam, "cpu_s_per_strain"),
           "lammps_cpu_s_per_strain_dynamics": med(lam, "cpu_s_per_strain_dynamics"),
           "lammps_ns_per_atom_step": med(lam, "ns_per_atom_step"),
           "edmd_cpu_s_per_strain": med(edm, "cpu_s_per_strain"),
           "edmd_collisions_per_cpu_s": med(edm, "collisions_per_cpu_s"),
           "edmd_collisions_per_strain": clock.per_strain,
           "lammps": lam, "edmd": edm}
    out["ratio"] = out["lammps_cpu_s_per_strain"] / out["edmd_cpu_s_per_strain"]
    out["ratio_dynamics"] = out["lammps_cpu_s_per_strain_dynamics"] / out["edmd_cpu_s_per_strain"]
    print(f"LAMMPS  {out['lammps_cpu_s_per_strain']:8.3g} CPU s/strain (production; "
          f"{out['lammps_cpu_s_per_strain_dynamics']:.3g} equilibration, "
          f"{out['lammps_ns_per_atom_step']:.0f} ns/atom-step wall)")
    print(f"EDMD    {out['edmd_cpu_s_per_strain']:8.3g} CPU s/strain "
          f"({out['edmd_collisions_per_cpu_s']:.3g} collisions/CPU s, "
          f"{out['edmd_collisions_per_strain']:.3g} collisions per strain)")
    print(f"ratio LAMMPS/EDMD: {out['ratio']:.1f}x (production), {out['ratio_dynamics']:.1f}x "
          f"(equilibration)")
    if ns.json_path:
        from hybridshear.io.atomic import write_text_atomic
        write_text_atomic(ns.json_path, json.dumps(out, indent=2) + "\n")
    return 0

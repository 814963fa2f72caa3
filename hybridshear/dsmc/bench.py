"""Enskog DSMC speed: ns per particle-step and collisions per second (median of repeats).

With one thread (``--threads 1``) the time is the CPU time of the process (one core); with more
threads the wall time counts (and the CPU time is printed beside it).  ``--against FILE`` prints the
ratio to a saved earlier bench (``--json FILE``).

Each measurement advances a driven USF (φ = 0.2, α = 0.8, anti-drag, δt = 0.1 mean free times
unless changed) by a fixed number of steps after a warm-up that also compiles the kernels.
"""
from __future__ import annotations

import json
import statistics
import time


def add_arguments(p) -> None:
    p.add_argument("--sizes", default="10000,1000000", help="comma-separated N (default 1e4,1e6)")
    p.add_argument("--repeats", type=int, default=3, help="repeats, the median is printed")
    p.add_argument("--phi", type=float, default=0.2)
    p.add_argument("--e-n", dest="e_n", type=float, default=0.8)
    p.add_argument("--drive", default="antidrag", choices=("none", "antidrag", "bgk"))
    p.add_argument("--dt", type=float, default=0.1, help="time step in mean free times")
    p.add_argument("--particle-steps", dest="work", type=float, default=2e8,
                   help="particle-steps per measurement (N x steps)")
    p.add_argument("--threads", default="1,2",
                   help="comma-separated Numba thread counts (default 1,2)")
    p.add_argument("--json", dest="json_path", default=None, help="also write the numbers here")
    p.add_argument("--against", metavar="FILE", help="compare with an earlier --json FILE")


def measure(n: int, phi: float, e_n: float, drive: str, dt: float, work: float,
            repeats: int, threads: int = 1) -> dict:
    """Median ns per particle-step and collisions per second for ``n`` particles on ``threads``
    Numba threads (per CPU second with one thread, per wall second with more)."""
    import numba

    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCReplica

    scene = DSMCScene(phi=phi, e_n=e_n, n_particles=n, drive=drive, dt=dt)
    steps = max(5, int(work / n))
    ns_list, cps_list, wall_list, cpu_list = [], [], [], []
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    for r in range(repeats):
        rep = DSMCReplica(scene, r)
        rep.advance(max(2, int(2.0 / dt)))  # warm-up: compile, adapt the majorant
        c0 = rep._n_coll_total
        t0 = time.perf_counter()
        c_0 = time.process_time()
        rep.advance(steps)
        cpu = time.process_time() - c_0
        wall = time.perf_counter() - t0
        # one thread: CPU time (on a shared machine wall time also counts other processes)
        used = cpu if threads == 1 else wall
        ns_list.append(1e9 * used / (steps * n))
        wall_list.append(1e9 * wall / (steps * n))
        cpu_list.append(1e9 * cpu / (steps * n))
        cps_list.append((rep._n_coll_total - c0) / used)
    return {"n_particles": n, "threads": threads, "steps": steps, "dt_mft": dt,
            "ns_per_particle_step": statistics.median(ns_list),
            "ns_per_particle_step_cpu": statistics.median(cpu_list),
            "collisions_per_s": statistics.median(cps_list),
            "ns_per_particle_step_wall": statistics.median(wall_list),
            "ns_per_particle_step_all": ns_list}


def main(ns) -> int:
    from hybridshear.errors import InputError
    try:
        sizes = [int(float(s)) for s in ns.sizes.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes={ns.sizes!r} is invalid: allowed comma-separated integers >= 2")
    if not sizes or min(sizes) < 2:
        raise InputError(f"--sizes={ns.sizes!r} is invalid: allowed comma-separated integers >= 2")
    if ns.repeats < 1:
        raise InputError(f"--repeats={ns.repeats} is invalid: allowed an integer >= 1")
    try:
        threads = [int(t) for t in ns.threads.split(",") if t.strip()]
    except ValueError:
        threads = []
    if not threads or min(threads) < 1:
        raise InputError(f"--threads={ns.threads!r} is invalid: allowed comma-separated "
                         f"integers >= 1")
    against = {}
    if ns.against:
        try:
            with open(ns.against) as fh:
                against = {(r["n_particles"], r.get("threads", 1)): r for r in json.load(fh)}
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"--against={ns.against!r} is invalid: allowed a DSMC bench JSON "
                             f"file ({exc})") from None
    out = []
    print(f"median of {ns.repeats}; dt = {ns.dt} mean free times, phi = {ns.phi}, "
          f"e_n = {ns.e_n}, {ns.drive}; 1 thread: CPU time, more: wall time")
    for n in sizes:
        one = None
        for th in threads:
            m = measure(n, ns.phi, ns.e_n, ns.drive, ns.dt, ns.work, ns.repeats, th)
            out.append(m)
            one = one or m["ns_per_particle_step"]
            line = (f"dsmc N={n:>9d} threads={th}: {m['ns_per_particle_step']:6.1f} ns per "
                    f"particle-step (cpu {m['ns_per_particle_step_cpu']:.1f}, wall "
                    f"{m['ns_per_particle_step_wall']:.1f}), speed-up vs 1 thread "
                    f"{one / m['ns_per_particle_step']:4.2f}, "
                    f"{m['collisions_per_s'] / 1e6:6.2f} M collisions/s")
            ref = against.get((n, th))
            if ref is not None:
                line += (f"; before {ref['ns_per_particle_step']:.1f} ns, speed-up "
                         f"{ref['ns_per_particle_step'] / m['ns_per_particle_step']:.2f}x")
            print(line, flush=True)
    if ns.json_path:
        from hybridshear.io.atomic import write_text_atomic
        write_text_atomic(ns.json_path, json.dumps(out, indent=2) + "\n")
    return 0

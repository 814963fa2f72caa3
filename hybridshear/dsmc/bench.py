"""Enskog DSMC speed: ns per particle-step and collisions per second (median of repeats).

With one thread (``--threads 1``) the time is the CPU time of the process (one core); with more
threads the wall time counts (and the CPU time is printed beside it).  ``--against FILE`` prints the
ratio to a saved earlier bench (``--json FILE``).  ``--kernels-from FILE`` times another version
of :mod:`hybridshear.dsmc.kernels` (e.g. main's ``kernels.py`` copied elsewhere) against this one
in one process, their calls alternated on copies of one state, and prints medians, quartiles and
the median ratio (the only fair before/after on a shared machine).

Each measurement advances a driven USF (φ = 0.2, α = 0.8, anti-drag, δt = 0.1 mean free times
unless changed) by a fixed number of steps after a warm-up that also compiles the kernels.
"""
from __future__ import annotations

import json
import math
import os
import statistics
import time

import numpy as np
from numba import njit
from numba.core.errors import NumbaError

from hybridshear.dsmc import kernels as K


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
    p.add_argument("--profile", action="store_true",
                   help="time the passes of a step separately (one thread) instead")
    p.add_argument("--kernels-from", dest="kernels_from", metavar="FILE", default=None,
                   help="another kernels.py: time it against this one, alternated in one process "
                        "(first thread count of --threads; CPU time on one thread)")


def measure(n: int, phi: float, e_n: float, drive: str, dt: float, work: float,
            repeats: int, threads: int = 1, replica: int = 0) -> dict:
    """Median ns per particle-step and collisions per second for ``n`` particles on ``threads``
    Numba threads (per CPU second with one thread, per wall second with more)."""
    import numba

    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCReplica

    scene = DSMCScene(phi=phi, e_n=e_n, n_particles=n, drive=drive, dt=dt)
    steps = max(5, int(work / n))
    ns_list, cps_list, wall_list, cpu_list = [], [], [], []
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    for r in range(replica, replica + repeats):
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


def _load() -> str:
    try:
        return "load average " + " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def _speeds(ns, sizes, threads, against) -> list[dict]:
    """Every N: the repeats of all thread counts interleaved (1, 2, 1, 2, ...), then medians."""
    import numba
    most = numba.config.NUMBA_NUM_THREADS
    if max(threads) > most:
        print(f"threads above NUMBA_NUM_THREADS = {most} left out")
        threads = [t for t in threads if t <= most] or [1]
    out = []
    print(f"median of {ns.repeats} (thread counts interleaved); dt = {ns.dt} mean free times, "
          f"phi = {ns.phi}, e_n = {ns.e_n}, {ns.drive}; 1 thread: CPU time, more: wall time; "
          f"{_load()}", flush=True)
    for n in sizes:
        runs = {th: [] for th in threads}
        for r in range(ns.repeats):
            for th in threads:
                runs[th].append(measure(n, ns.phi, ns.e_n, ns.drive, ns.dt, ns.work, 1, th,
                                        replica=r))
        for th in threads:
            rs = runs[th]
            m = {k: rs[0][k] for k in ("n_particles", "threads", "steps", "dt_mft")}
            for k in ("ns_per_particle_step", "ns_per_particle_step_cpu", "collisions_per_s",
                      "ns_per_particle_step_wall"):
                m[k] = statistics.median(x[k] for x in rs)
            m["ns_per_particle_step_all"] = [x["ns_per_particle_step"] for x in rs]
            # wall time against wall time of the same round (the rounds are interleaved)
            first = runs[threads[0]]
            m["speedup_wall"] = statistics.median(
                a["ns_per_particle_step_wall"] / b["ns_per_particle_step_wall"]
                for a, b in zip(first, rs))
            out.append(m)
            line = (f"dsmc N={n:>9d} threads={th}: {m['ns_per_particle_step']:6.1f} ns per "
                    f"particle-step (cpu {m['ns_per_particle_step_cpu']:.1f}, wall "
                    f"{m['ns_per_particle_step_wall']:.1f}), wall speed-up vs {threads[0]} "
                    f"thread(s) {m['speedup_wall']:4.2f}, "
                    f"{m['collisions_per_s'] / 1e6:6.2f} M collisions/s")
            ref = against.get((n, th))
            if ref is not None:
                line += (f"; before {ref['ns_per_particle_step']:.1f} ns, speed-up "
                         f"{ref['ns_per_particle_step'] / m['ns_per_particle_step']:.2f}x")
            print(line, flush=True)
    print(f"done; {_load()}")
    return out


# ------------------------------------------------------------------- one-process A/B --
def _load_kernels(path: str):
    """The module at ``path``, imported under its file name (Numba's cache of its kernels records
    the module's name and imports it again on loading)."""
    import importlib.util
    import sys
    from pathlib import Path
    name = Path(path).stem
    if name in sys.modules:
        raise ImportError(f"a module named {name!r} is already imported: copy the file under "
                          f"another name")
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None:
        raise OSError(f"cannot import {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _quartiles(x: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(x, n=4) if len(x) > 1 else [x[0]] * 3
    return q[0], statistics.median(x), q[2]


def alternate(other, n: int, phi: float, e_n: float, drive: str, dt: float, work: float,
              rounds: int, threads: int = 1) -> dict:
    """ns per particle-step of ``run_steps`` of the kernels module ``other`` and of this package's,
    on copies of one warmed-up state, called alternately (ABBA order) ``rounds`` times each."""
    import numba

    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCReplica

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    clock = time.process_time if threads == 1 else time.perf_counter
    rep = DSMCReplica(DSMCScene(phi=phi, e_n=e_n, n_particles=n, drive=drive, dt=dt), 0)
    rep.advance(max(2, int(2.0 / dt)))
    steps = max(K.SORT_EVERY, int(work / n) // K.SORT_EVERY * K.SORT_EVERY)
    sides = {}
    for name, mod in (("other", other), ("this", K)):
        st = (rep._v.copy(), rep._state.copy(), rep._prm.copy(), np.zeros(K.ACC_SIZE),
              rep._rng.copy(), mod.workspace(n))
        try:
            mod.run_steps(st[0], K.SORT_EVERY, *st[1:])  # compile, settle the majorant
        except (TypeError, ValueError, IndexError, AttributeError, NumbaError) as exc:
            if mod is K:
                raise
            from hybridshear.errors import InputError
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise InputError(f"--kernels-from: its run_steps does not take this package's "
                             f"state ({type(exc).__name__}: {first}); allowed a DSMC kernels.py "
                             f"of the same interface") from None
        sides[name] = (mod, st)
    t = {"other": [], "this": []}
    for r in range(rounds):
        for name in (("other", "this") if r % 2 == 0 else ("this", "other")):
            mod, st = sides[name]
            c = clock()
            mod.run_steps(st[0], steps, *st[1:])
            t[name].append(1e9 * (clock() - c) / (steps * n))
    ratio = [a / b for a, b in zip(t["other"], t["this"])]
    return {"n_particles": n, "threads": threads, "steps": steps, "rounds": rounds,
            "other_ns": _quartiles(t["other"]), "this_ns": _quartiles(t["this"]),
            "ratio_other_over_this": _quartiles(ratio)}


# ------------------------------------------------------------------------------ profile --
@njit(cache=True)
def _count_all(reps, nn, seed, u_g, cnt, gstart):
    for r in range(reps):
        for c in range(cnt.shape[0]):
            K._chunk_count(c, nn, seed + np.uint64(r), u_g, cnt)


def _offsets(cnt, gstart):
    tot = cnt.sum(axis=0)
    gstart[0] = 0
    gstart[1:] = np.cumsum(tot)
    cnt[:] = gstart[:-1][None, :] + np.cumsum(cnt, axis=0) - cnt


@njit(cache=True)
def _scatter_all(nn, seed, u_g, src, out, cnt):
    for c in range(cnt.shape[0]):
        K._chunk_scatter(c, nn, seed, u_g, src, out, cnt)


@njit(cache=True)
def _groups_all(nn, m, seed, fresh, inp, v, gstart, gsum, h, gmax, a):
    for g in range(gstart.shape[0] - 1):
        K._group_step(g, nn, m, seed, fresh, inp, v, gstart, gsum, 1.0, 0.0, 0.0, 0.0, h, gmax, a, 0.9,
                    0.09)


def profile(n: int, phi: float, e_n: float, drive: str, dt: float, work: float,
            repeats: int) -> dict:
    """ns per particle-step of the passes of one step on one thread, medians of ``repeats``:
    the counting (random group keys) and the scatter into the groups (per step: a re-sort's cost
    over :data:`~hybridshear.dsmc.kernels.SORT_EVERY`), the group pass without
    candidates (drive correction and streaming) and with them (the difference: the collisions),
    and the whole step (``run_steps``; the rest is the per-step bookkeeping)."""
    import numba

    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCReplica

    numba.set_num_threads(1)
    rep = DSMCReplica(DSMCScene(phi=phi, e_n=e_n, n_particles=n, drive=drive, dt=dt), 0)
    rep.advance(max(2, int(2.0 / dt)))
    w_buf, cnt, gstart, gsum = rep._work
    st, prm = rep._state, rep._prm
    a, gmax = st[0], st[1]
    dts = prm[3] / (4.0 * math.sqrt(math.pi) * prm[0] * prm[1] * math.sqrt(st[8]))
    m = int(0.5 * n * prm[0] * prm[1] * 4.0 * math.pi * K._majorant(gmax, 0.5 * abs(a)) * dts)
    u_g = np.uint64(cnt.shape[1])
    reps = max(1, int(work / n / 4))
    seed = np.uint64(12345)
    v = rep._v
    many = cnt.shape[1] > 1

    def cpu(f, *args):
        t = time.process_time()
        f(*args)
        return time.process_time() - t

    def one_round():
        t = {}
        if many:
            t["count"] = cpu(_count_all, reps, n, seed, u_g, cnt, gstart) / reps
            ts = 0.0
            for r in range(reps):
                _count_all(1, n, seed, u_g, cnt, gstart)
                _offsets(cnt, gstart)
                ts += cpu(_scatter_all, n, seed, u_g, v, w_buf, cnt)
            t["scatter"] = ts / reps
            # a re-sort every SORT_EVERY steps: its share of one step
            t["count"] /= K.SORT_EVERY
            t["scatter"] /= K.SORT_EVERY
        # the streaming in place (three steps in four; a re-sort step streams from the buffer)
        t["stream"] = cpu(lambda: [_groups_all(n, 0, seed, False, v, v, gstart, gsum, 0.0, gmax, a)
                                   for _ in range(reps)]) / reps
        # the collisions from the same velocities every time (without the anti-drag, repeated
        # passes would cool the gas, and a cold gas rejects its candidates early and cheaply)
        v0 = v.copy()
        tg = 0.0
        for r in range(reps):
            v[:] = v0
            tg += cpu(_groups_all, n, m, seed + np.uint64(r), False, v, v, gstart, gsum, 0.0,
                      gmax, a)
        t["collide"] = tg / reps - t["stream"]
        acc = np.zeros(K.ACC_SIZE)
        t["step"] = cpu(K.run_steps, v, reps, st, prm, acc, rep._rng, rep._work) / reps
        t["rest"] = t["step"] - sum(t[k] for k in ("count", "scatter", "stream", "collide")
                                    if k in t)
        return t

    one_round()  # compile
    rounds = [one_round() for _ in range(repeats)]
    out = {"n_particles": n, "groups": int(cnt.shape[1]), "candidates_per_particle_step": m / n,
           "collisions_per_candidate": float(rep._n_coll_total) / max(
               rep.steps * m, 1)}
    for k in rounds[0]:
        out[k] = statistics.median(1e9 * r[k] / n for r in rounds)
    return out


def _print_profile(pr: dict) -> None:
    print(f"-- profile N = {pr['n_particles']} ({pr['groups']} groups, re-sorted every "
          f"{K.SORT_EVERY} steps (count and scatter per step), "
          f"{pr['candidates_per_particle_step']:.3f} candidates per particle-step, one thread; "
          f"{_load()}):")
    for k in ("count", "scatter", "stream", "collide", "rest", "step"):
        if k in pr:
            share = 100.0 * pr[k] / pr["step"]
            print(f"   {k:8s} {pr[k]:6.2f} ns per particle-step ({share:4.0f} %)")


def main(ns) -> int:
    from hybridshear.errors import InputError
    try:
        sizes = [int(float(s)) for s in ns.sizes.split(",") if s.strip()]
    except (ValueError, OverflowError):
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
    from hybridshear.bench import check_bench_paths, number, read_rows
    number("--particle-steps", ns.work)
    if ns.kernels_from and ns.profile:  # (--profile was silently ignored)
        raise InputError("--kernels-from is invalid with --profile: allowed one of them")
    if ns.against and (ns.kernels_from or ns.profile):
        mode = "--kernels-from" if ns.kernels_from else "--profile"
        raise InputError(f"--against is invalid with {mode}: allowed only with the plain bench "
                         f"(its ratio is to a plain bench's --json)")
    from hybridshear.dsmc.scene import DSMCScene
    for n in sizes:  # a bad scene value is refused before anything is imported or timed
        DSMCScene(phi=ns.phi, e_n=ns.e_n, n_particles=n, drive=ns.drive, dt=ns.dt)
    check_bench_paths(ns.json_path, {"--against": ns.against, "--kernels-from": ns.kernels_from})
    against = {}
    if ns.against:
        rows = read_rows("--against", ns.against,
                         {"n_particles": int, "ns_per_particle_step": (int, float)},
                         "a DSMC bench JSON file (--json of the plain bench)")
        against = {(r["n_particles"], r.get("threads", 1)): r for r in rows}
    if ns.kernels_from:
        try:
            other = _load_kernels(ns.kernels_from)
        except (OSError, ImportError, SyntaxError) as exc:
            raise InputError(f"--kernels-from={ns.kernels_from!r} is invalid: allowed a DSMC "
                             f"kernels.py ({exc})") from None
        missing = [f for f in ("run_steps", "workspace") if not callable(getattr(other, f, None))]
        if missing:
            raise InputError(f"--kernels-from={ns.kernels_from!r} is invalid (no "
                             f"{' or '.join(missing)}): allowed a DSMC kernels.py")
        print(f"{ns.kernels_from} (other) against this package's kernels, alternated in one "
              f"process, {ns.repeats} rounds each; {'CPU' if threads[0] == 1 else 'wall'} time, "
              f"{threads[0]} thread(s); {_load()}", flush=True)
        out = []
        for n in sizes:
            m = alternate(other, n, ns.phi, ns.e_n, ns.drive, ns.dt, ns.work, ns.repeats,
                          threads[0])
            out.append(m)
            (o1, o, o3), (t1, t, t3), (r1, r, r3) = (m["other_ns"], m["this_ns"],
                                                     m["ratio_other_over_this"])
            print(f"dsmc N={n:>9d}: other {o:6.2f} ns per particle-step (IQR {o1:.2f}-{o3:.2f}), "
                  f"this {t:6.2f} ({t1:.2f}-{t3:.2f}); other/this median {r:.3f} "
                  f"(IQR {r1:.3f}-{r3:.3f}); {_load()}", flush=True)
    elif ns.profile:
        out = [profile(n, ns.phi, ns.e_n, ns.drive, ns.dt, ns.work, ns.repeats) for n in sizes]
        for pr in out:
            _print_profile(pr)
    else:
        out = _speeds(ns, sizes, threads, against)
    if ns.json_path:
        from hybridshear.io.atomic import write_text_atomic
        write_text_atomic(ns.json_path, json.dumps(out, indent=2) + "\n")
    return 0

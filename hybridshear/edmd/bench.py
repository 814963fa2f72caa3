"""EDMD speed: collisions per CPU second on the reference scenes and the cost growth with N.

Three scenes at N = 4000 (elastic equilibrium φ = 0.45; sheared φ = 0.5, e_n = 0.9 smooth; the same
rough with e_t = 1) and the elastic and sheared scenes over ``--sizes`` (the cost per collision
relative to the smallest N).  Rates are medians of ``--repeats`` timed stretches of one warmed-up
run, per CPU second of this process (the single-core speed on a shared machine) and per wall
second.  ``--against FILE`` prints the ratio to a saved earlier bench (``--json FILE``).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from hybridshear.edmd import buckets as BQ
from hybridshear.edmd import kernel as K
from hybridshear.edmd import layout as L
from hybridshear.edmd import neighbours as NB
from hybridshear.edmd.buckets import bq_update
from hybridshear.edmd.calendar import heap_build, heap_update
from hybridshear.edmd.simulation import STATE, Simulation
from hybridshear.scene import Scene

#: (label, scene keywords) of the benchmark scenes
SCENES = {
    "elastic": ("elastic equilibrium phi=0.45", dict(phi=0.45, e_n=1.0, e_t=-1.0, shear_rate=0.0)),
    "sheared": ("sheared phi=0.5 e_n=0.9 smooth", dict(phi=0.5, e_n=0.9, e_t=-1.0, shear_rate=1.0)),
    "rough": ("sheared phi=0.5 e_n=0.9 rough e_t=1", dict(phi=0.5, e_n=0.9, e_t=1.0,
                                                           shear_rate=1.0)),
    # the dilute end of the Table 2 sweep (N = 500 there): the list rebuilds' share is largest
    "dilute": ("sheared phi=0.41 e_n=0.7 smooth", dict(phi=0.41, e_n=0.7, e_t=-1.0,
                                                      shear_rate=1.0)),
}
#: N of the side-by-side table
N_MAIN = 4000
#: scenes whose cost growth with N is measured
SCALING = ("elastic", "sheared")


def measure(scene: Scene, warm: float, collisions: int, repeats: int,
            production: bool = False) -> dict:
    """Warm up ``warm`` collisions per particle, then time ``repeats`` stretches of
    ``collisions`` collisions (``production``: with the production accumulators on, as in the
    production part of a run); return the median rates, the memory per particle and the events
    per collision of the timed stretches."""
    sim = Simulation(scene)
    sim.advance_collisions(int(warm * scene.n_particles / 2))
    if production:
        sim.start_measuring()
    cnt = sim.s["cnt"]
    e0, c0coll = int(cnt[L.C_EVENTS]), sim.collisions
    rates, cpu_rates = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.advance_collisions(collisions)
        rates.append(collisions / (time.perf_counter() - t0))
        cpu_rates.append(collisions / max(time.process_time() - c0, 1e-9))
    nbytes = L.state_nbytes(sim.s, STATE)
    d = sim.diagnostics
    return {"n": scene.n_particles, "collisions_per_s": statistics.median(rates),
            "collisions_per_cpu_s": statistics.median(cpu_rates), "cpu_rates": cpu_rates,
            "bytes_per_particle": nbytes / scene.n_particles, "overlaps": d["overlaps"],
            "events_per_collision": (int(cnt[L.C_EVENTS]) - e0) / max(sim.collisions - c0coll, 1)}


# ------------------------------------------------------------------------------ profile --
@njit(cache=True, error_model="numpy", _nrt=False)
def _predict_every(reps, P, C, E, Q, order, pbuf):
    """Full predictions (over the neighbour list) of every particle, in the (random) ``order``
    as in a run."""
    t = Q.clk[L.T_NOW]
    for _ in range(reps):
        for i in order:
            K.predict(i, t, P.hot, C.ctr, C.nbr, C.nn, E.ev_kind, E.ev_j, E.ev_jc, P.count,
                      Q.fp, Q.clk, pbuf)


@njit(cache=True, error_model="numpy", _nrt=False)
def _rebuild_every(P, C, T, Q, order, scratch, lbuf):
    """A new shell and list for every particle, in ``order`` (as the shell exits do)."""
    t = Q.clk[L.T_NOW]
    ok = True
    for i in order:
        ok &= K.rebuild(i, t, P.pos, P.vel, P.omg, P.tp, P.tb, P.tacc, P.nonaff, P.img, C.ctr,
                        C.head, C.nxt, C.nbr, C.nn, T.acc, T.prof, T.cnt, Q.fp, Q.ip, Q.clk,
                        scratch, lbuf)
    return ok


@njit(cache=True, error_model="numpy", _nrt=False)
def _heap_churn(m, heap, hkey, hpos, key, scale, seed):
    """Pop-and-reschedule: the top's key moves on by an exponential time of mean ``scale``."""
    np.random.seed(seed)
    for _ in range(m):
        i = heap[0]
        key[i] += np.random.exponential(scale)
        heap_update(heap, hkey, hpos, i, key[i])


@njit(cache=True, error_model="numpy", _nrt=False)
def _bucket_churn(m, qt, qnx, qpv, wh, bh, qs, qf, key, scale, seed):
    """:func:`_heap_churn` on the bucket queue."""
    np.random.seed(seed)
    for _ in range(m):
        i = wh[0]
        key[i] += np.random.exponential(scale)
        bq_update(i, key[i], qt, qnx, qpv, wh, bh, qs, qf)


@intrinsic
def _cycles(typingctx):
    """The processor's time-stamp counter (``llvm.readcyclecounter``)."""
    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(builder.module,
                                            ir.FunctionType(ir.IntType(64), []),
                                            "llvm.readcyclecounter")
        return builder.call(fn, [])
    return types.int64(), codegen


#: phases of an event timed by :func:`_timed_loop`
PHASES = ("queue: pop and checks", "prediction", "queue: update", "collision (incl. advance)",
          "rebuild (advance, fold, relist)", "prefetch")


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _timed_reschedule(i, t, start, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk,
                      pbuf, E, bucketed, cyc):
    """Predict ``i``'s next event and update its place in the queue, the two timed from
    ``start`` into the prediction and queue-update phases of ``cyc``; returns the counter after
    both."""
    key = K.predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, pbuf)
    b = _cycles()
    cyc[1] += b - start
    K._reschedule(i, key, bucketed, E.heap, E.hkey, E.hpos, E.qt, E.qnx, E.qpv, E.wh, E.bh,
                  E.qs, E.qf)
    c = _cycles()
    cyc[2] += c - b
    return c


@njit(cache=True, error_model="numpy", _nrt=False)
def _timed_loop(max_events, P, C, E, T, Q, cyc, scratch, pbuf):
    """The event loop of :func:`hybridshear.edmd.kernel._event_loop` (the same calls in the
    same order: the events and the state come out identical, tested) with the time-stamp
    counter read between its phases; ``cyc[k]`` accumulates the ticks of phase ``PHASES[k]``,
    ``cyc[len(PHASES)]`` the ticks of the whole.  Returns ``K.LOOP_STOP`` after ``max_events``
    (or a failure: see the status), ``K.LOOP_LISTFULL`` or ``K.LOOP_REBASE`` as that loop
    does."""
    pos, vel, omg, hot, tp, tb, tacc, nonaff = (P.pos, P.vel, P.omg, P.hot, P.tp, P.tb, P.tacc,
                                                P.nonaff)
    tlast, rapid, count, img = P.tlast, P.rapid, P.count, P.img
    ctr, head, nxt, nbr, nn = C.ctr, C.head, C.nxt, C.nbr, C.nn
    ev_kind, ev_j, ev_jc, heap, hkey, hpos = E.ev_kind, E.ev_j, E.ev_jc, E.heap, E.hkey, E.hpos
    acc, prof, cnt, diag = T.acc, T.prof, T.cnt, T.diag
    fp, ip, clk = Q.fp, Q.ip, Q.clk
    far = hot.shape[0] >= K.PREFETCH_MIN_N
    ahead = hot.shape[0] >= K.PREFETCH_AHEAD_MIN_N
    bucketed = E.bh.shape[0] > 0
    qt, qnx, wh, qs = E.qt, E.qnx, E.wh, E.qs
    start = _cycles()
    for _ in range(max_events):
        a = _cycles()
        i, t = K._top(heap, hkey, qt, wh, bucketed)
        if not (t < K.INF):
            cnt[L.C_STATUS] = L.ST_NAN
            return K.LOOP_STOP
        clk[L.T_NOW] = t
        cnt[L.C_EVENTS] += 1
        kind = ev_kind[i]
        if kind == L.EV_COLLISION:
            j = ev_j[i]
            if count[j] != ev_jc[i]:
                cnt[L.C_INVALID] += 1
                b = _cycles()
                cyc[0] += b - a
                d = _timed_reschedule(i, t, b, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count,
                                      fp, clk, pbuf, E, bucketed, cyc)
                if far:
                    K._prefetch_ahead(heap, hkey, hot, omg, tacc, nonaff, tlast, rapid, count,
                                      ctr, nbr, nn, ev_kind, ev_j, ev_jc, hpos, ip, ahead,
                                      bucketed, qt, qnx, wh, qs)
                cyc[5] += _cycles() - d
                continue
            b = _cycles()
            cyc[0] += b - a
            if far:
                if not ahead:
                    K._prefetch_partners(i, hot, nbr, nn)
                K._prefetch_partners(j, hot, nbr, nn)
                if ahead:
                    K._prefetch_slot(j, heap, hkey, hpos, bucketed, qnx)
            c = _cycles()
            cyc[5] += c - b
            K._collide(i, j, t, pos, vel, omg, tp, tacc, nonaff, tlast, rapid, count, acc, prof,
                       cnt, diag, fp, ip, clk)
            d = _cycles()
            cyc[3] += d - c
            f = _timed_reschedule(i, t, d, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count,
                                  fp, clk, pbuf, E, bucketed, cyc)
            _timed_reschedule(j, t, f, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count,
                              fp, clk, pbuf, E, bucketed, cyc)
            if cnt[L.C_STATUS] != 0:
                return K.LOOP_STOP
        else:
            cnt[L.C_HORIZON if kind == L.EV_HORIZON else L.C_CELL] += 1
            b = _cycles()
            cyc[0] += b - a
            if not K.rebuild(i, t, pos, vel, omg, tp, tb, tacc, nonaff, img, ctr, head, nxt, nbr,
                             nn, acc, prof, cnt, fp, ip, clk, scratch, pbuf):
                return K.LOOP_LISTFULL
            c = _cycles()
            cyc[4] += c - b
            _timed_reschedule(i, t, c, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count,
                              fp, clk, pbuf, E, bucketed, cyc)
        h = _cycles()
        if far:
            K._prefetch_ahead(heap, hkey, hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr,
                              nn, ev_kind, ev_j, ev_jc, hpos, ip, ahead, bucketed, qt, qnx, wh,
                              qs)
        cyc[5] += _cycles() - h
        if t > fp[L.REBASE]:
            cyc[len(PHASES)] += _cycles() - start
            return K.LOOP_REBASE
    cyc[len(PHASES)] += _cycles() - start
    return K.LOOP_STOP


@njit(cache=True, _nrt=False)
def _timer_cost(m):
    """Ticks of one empty timed phase (a pair of counter reads and the sum), averaged."""
    s = 0
    for _ in range(m):
        a = _cycles()
        s += _cycles() - a
    return s / m


def run_timed(sim: Simulation, events: int, cyc: np.ndarray) -> None:
    """Process ``events`` events of ``sim`` in :func:`_timed_loop` (the ticks of its phases
    added to ``cyc``), rebasing the clock between its calls as
    :func:`hybridshear.edmd.kernel.run_events` does; stops early on a failure or a full list."""
    cnt = sim.s["cnt"]
    scratch = NB.link_scratch(sim.s["ip"], sim.s["nbr"])
    pbuf = K.pair_buffer(sim.s["nbr"])
    end = int(cnt[L.C_EVENTS]) + events
    while True:
        why = _timed_loop(end - int(cnt[L.C_EVENTS]), *sim.kstate, cyc, scratch, pbuf)
        if why != K.LOOP_REBASE:
            return
        cnt[L.C_REBASE] += 1
        p, c, e, _, q = sim.kstate
        K.rebase(p, c, e, q)


def timed_profile(scene: Scene, warm: float, events: int) -> dict:
    """Where an event's time goes, measured inside the running event loop (:func:`_timed_loop`,
    the time-stamp counter read between the phases) over ``events`` events after ``warm``
    collisions per particle: the CPU time per collision split in the shares of the ticks
    (less the counter reads' own cost, ``timer_ns`` per phase)."""
    sim = Simulation(scene)
    sim.advance_collisions(int(warm * scene.n_particles / 2))
    cnt = sim.s["cnt"]
    cyc = np.zeros(len(PHASES) + 1, np.int64)
    c0, e0 = int(cnt[L.C_COLL]), int(cnt[L.C_EVENTS])
    k0 = {k: int(cnt[k]) for k in (L.C_CELL, L.C_HORIZON, L.C_INVALID)}
    over = _timer_cost(1000)
    run_timed(sim, 0, cyc)  # compile
    cpu0 = time.process_time()
    run_timed(sim, events, cyc)
    cpu = time.process_time() - cpu0
    ncoll = int(cnt[L.C_COLL]) - c0
    nev = int(cnt[L.C_EVENTS]) - e0
    ninv = int(cnt[L.C_INVALID]) - k0[L.C_INVALID]
    pairs = {0: nev, 1: nev + ncoll, 2: nev + ncoll, 3: ncoll, 4: nev - ncoll - ninv,
             5: nev + ncoll}
    parts = {}
    # the ticks count wall time (of other processes too, on a shared machine: in proportion):
    # the shares of the loop's ticks split its CPU time
    total = 1e9 * cpu / ncoll
    ns_per_tick = total * ncoll / max(cyc[len(PHASES)], 1)
    for k, name in enumerate(PHASES):
        parts[name] = max(cyc[k] - pairs[k] * over, 0) * ns_per_tick / ncoll
    parts["rest (loop, timer)"] = total - sum(parts.values())
    per = {"events": nev / ncoll, "rebuilds": (int(cnt[L.C_CELL]) - k0[L.C_CELL]) / ncoll,
           "horizon": (int(cnt[L.C_HORIZON]) - k0[L.C_HORIZON]) / ncoll,
           "invalid": (int(cnt[L.C_INVALID]) - k0[L.C_INVALID]) / ncoll}
    return {"n": scene.n_particles, "ns_per_collision": total, "parts_ns": parts,
            "timer_ns": over * ns_per_tick, "per_collision": per}


def _cpu(fn, *args) -> tuple[float, object]:
    c0 = time.process_time()
    out = fn(*args)
    return time.process_time() - c0, out


def profile(scene: Scene, warm: float, collisions: int) -> dict:
    """Where a collision's time goes: full predictions, list rebuilds and updates of the event
    queue the run uses (the heap, or the bucket queue from ``BUCKET_MIN_N`` on) timed alone on
    copies of a warmed-up state (compiled as the event loop is, without reference
    counting), weighted by the event counts of a timed stretch; the rest (collision dynamics,
    accounting, loop) is the difference."""
    sim = Simulation(scene)
    sim.advance_collisions(int(warm * scene.n_particles / 2))
    cnt = sim.s["cnt"]
    keys = (L.C_COLL, L.C_EVENTS, L.C_CELL, L.C_INVALID, L.C_HORIZON)
    before = {k: int(cnt[k]) for k in keys}
    c_all, _ = _cpu(sim.advance_collisions, collisions)
    d = {k: int(cnt[k]) - before[k] for k in keys}
    ncoll = d[L.C_COLL]
    n = scene.n_particles
    per = {"rebuilds": d[L.C_CELL] / ncoll, "invalid": d[L.C_INVALID] / ncoll,
           "horizon": d[L.C_HORIZON] / ncoll, "events": d[L.C_EVENTS] / ncoll}
    reps = max(1, collisions // n)
    order = np.random.default_rng(0).permutation(n)

    def fresh():
        s2 = {k: v.copy() for k, v in sim.s.items() if k in STATE}
        L.relayout(s2)
        return L.pack(s2)

    kp, kc, ke, kt, kq = fresh()
    pbuf = K.pair_buffer(kc.nbr)
    _predict_every(1, kp, kc, ke, kq, order, pbuf)  # compile
    t_pred, _ = _cpu(_predict_every, reps, kp, kc, ke, kq, order, pbuf)
    t_pred /= reps * n
    scratch, lbuf = NB.link_scratch(sim.s["ip"], kc.nbr), K.pair_buffer(kc.nbr)
    kp, kc, ke, kt, kq = fresh()
    _rebuild_every(kp, kc, kt, kq, order[:10], scratch, lbuf)  # compile
    kp, kc, ke, kt, kq = fresh()
    t_reb, _ = _cpu(_rebuild_every, kp, kc, kt, kq, order, scratch, lbuf)
    t_reb /= n
    key = sim.event_times()
    finite = key[np.isfinite(key)]
    scale = float(np.mean(finite - finite.min())) * 2.0 if finite.size else 1.0
    key[~np.isfinite(key)] = finite.max() if finite.size else 0.0
    m = 20 * collisions
    bucketed = sim.s["bh"].shape[0] > 0
    if bucketed:  # the queue the run uses
        q = BQ.bq_arrays(n)
        qa = (q["qt"], q["qnx"], q["qpv"], q["wh"], q["bh"], q["qs"], q["qf"])
        BQ.bq_build(float(key.min()), key.copy(), np.arange(n), *qa)
        _bucket_churn(10, *qa, key, scale, 1)
        t_queue, _ = _cpu(_bucket_churn, m, *qa, key, scale, 2)
    else:
        heap, hpos, hkey = np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(n)
        heap_build(heap, hkey, hpos, key)
        _heap_churn(10, heap, hkey, hpos, key, scale, 1)
        t_queue, _ = _cpu(_heap_churn, m, heap, hkey, hpos, key, scale, 2)
    t_queue /= m
    queue = "bucket queue" if bucketed else "heap"
    total = c_all / ncoll
    # full predictions: both partners, invalid events, and after every rebuild
    n_reb = per["rebuilds"] + per["horizon"]
    n_pred = 2.0 + per["invalid"] + n_reb
    n_update = 2.0 + per["invalid"] + n_reb
    parts = {"prediction (neighbour list)": n_pred * t_pred, "list rebuild": n_reb * t_reb,
             f"queue update ({queue}, churned alone)": n_update * t_queue}
    parts["rest (collide, advance, loop)"] = total - sum(parts.values())
    return {"n": n, "ns_per_collision": 1e9 * total,
            "parts_ns": {k: 1e9 * v for k, v in parts.items()},
            "unit_ns": {"predict": 1e9 * t_pred, "rebuild": 1e9 * t_reb,
                        "queue_update": 1e9 * t_queue}, "queue": queue, "per_collision": per}


def _print_profile(label: str, pr: dict) -> None:
    tot = pr["ns_per_collision"]
    print(f"-- profile: {label}, N = {pr['n']}: {tot:.0f} ns per collision "
          f"({', '.join(f'{k} {v:.2f}' for k, v in pr['per_collision'].items())} per collision)")
    for k, v in pr["parts_ns"].items():
        print(f"   {k:40s} {v:7.0f} ns  {100 * v / tot:5.1f} %")
    print("   unit costs: " + ", ".join(f"{k} {v:.0f} ns" for k, v in pr["unit_ns"].items()))


def _print_timed(label: str, pr: dict) -> None:
    tot = pr["ns_per_collision"]
    print(f"-- in the loop: {label}, N = {pr['n']}: {tot:.0f} ns per collision (counter read "
          f"{pr['timer_ns']:.1f} ns, subtracted)")
    for k, v in pr["parts_ns"].items():
        print(f"   {k:40s} {v:7.0f} ns  {100 * v / tot:5.1f} %")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sizes", default="500,4000,32000",
                   help="particle numbers of the N scaling (4k^3; '' to skip)")
    p.add_argument("--scenes", default="elastic,sheared,rough",
                   help="scenes of the N = 4000 table (elastic, sheared, rough)")
    p.add_argument("--collisions", type=int, default=500_000, help="collisions per timing")
    p.add_argument("--repeats", type=int, default=3, help="timings per point (median)")
    p.add_argument("--warm", type=float, default=20.0, help="warm-up, collisions per particle")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.add_argument("--against", metavar="FILE", help="compare with an earlier --json FILE")
    p.add_argument("--production", action="store_true",
                   help="time with the production accumulators on (stress, profiles, bond order)")
    p.add_argument("--profile", action="store_true",
                   help="only the time breakdown of a collision (unit costs, and in the running "
                        "loop) in the scenes, at N = --profile-n")
    p.add_argument("--profile-n", default=str(N_MAIN), metavar="N[,N...]",
                   help=f"particle numbers of --profile (default {N_MAIN})")


def _print_row(r: dict, ref: dict | None) -> None:
    line = (f"{r['label']:38s} {r['n']:7d} {r['collisions_per_cpu_s']:12.4g} "
            f"{r['collisions_per_s']:12.4g} {r.get('cost_vs_smallest', 1.0):9.3f} "
            f"{r['bytes_per_particle']:10.0f} {r['events_per_collision']:11.3f}")
    if ref is not None:
        line += f" {ref['collisions_per_cpu_s']:12.4g} {r['collisions_per_cpu_s'] / ref['collisions_per_cpu_s']:7.3f}"
    print(line, flush=True)


def main(ns: argparse.Namespace) -> int:
    from hybridshear.errors import InputError
    from hybridshear.io.atomic import write_text_atomic
    try:
        sizes = [int(s) for s in ns.sizes.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes={ns.sizes!r} is invalid: allowed comma-separated integers "
                         f"4k^3 >= 500") from None
    scenes = [s.strip() for s in ns.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in SCENES]
    if bad:
        raise InputError(f"--scenes={ns.scenes!r} is invalid: allowed a list of "
                         f"{', '.join(SCENES)}")
    try:
        profile_n = [int(v) for v in str(ns.profile_n).split(",") if v.strip()]
    except ValueError:
        profile_n = []
    if not profile_n or min(profile_n) < 500:
        raise InputError(f"--profile-n={ns.profile_n!r} is invalid: allowed comma-separated "
                         f"integers 4k^3 >= 500")
    if ns.repeats < 1 or ns.collisions < 1:
        raise InputError("--repeats and --collisions are invalid: allowed integers >= 1")
    from hybridshear.bench import check_bench_paths, number, read_rows
    number("--warm", ns.warm, zero_ok=True)
    if ns.against and ns.profile:
        raise InputError("--against is invalid with --profile: allowed only with the rate table "
                         "(its ratio is to a table's --json)")
    check_bench_paths(ns.json, {"--against": ns.against})
    for n in sizes:  # a bad N is refused before the N = 4000 table is timed
        Scene(n_particles=n, **SCENES["sheared"][1])
    against = {}
    if ns.against:
        old = read_rows("--against", ns.against, {"key": str, "table": str, "n": int,
                                                  "collisions_per_cpu_s": (int, float)},
                        "an EDMD bench JSON file (--json of the rate table)")
        against = {(r["key"], r["table"], r["n"]): r for r in old}
    head = (f"{'scene':38s} {'N':>7s} {'coll/cpu s':>12s} {'coll/wall s':>12s} {'cost/N0':>9s} "
            f"{'B/particle':>10s} {'events/coll':>11s}")
    if against:
        head += f" {'before':>12s} {'ratio':>7s}"
    if ns.profile:
        out = []
        for key in scenes:
            label, kw = SCENES[key]
            for n in profile_n:
                pr = profile(Scene(n_particles=n, **kw), ns.warm, ns.collisions)
                pr["key"] = key
                out.append(pr)
                _print_profile(label, pr)
                tp = timed_profile(Scene(n_particles=n, **kw), ns.warm, ns.collisions)
                tp["key"] = key
                tp["kind"] = "in loop"
                out.append(tp)
                _print_timed(label, tp)
        if ns.json:
            write_text_atomic(ns.json, json.dumps(out, indent=2))
        return 0
    rows = []
    jobs = [("main", k, N_MAIN) for k in scenes]
    jobs += [("scaling", k, n) for k in SCALING for n in sizes]
    print(f"median of {ns.repeats} x {ns.collisions} collisions (CPU time of this process)"
          + (", production accumulators on" if ns.production else ""))
    print(head)
    base: dict[str, float] = {}
    table = None
    for tab, key, n in jobs:
        if tab != table:
            table = tab
            print(f"-- {'N = 4000 scenes' if tab == 'main' else 'cost growth with N'}")
        label, kw = SCENES[key]
        r = measure(Scene(n_particles=n, **kw), ns.warm, ns.collisions, ns.repeats,
                    ns.production)
        r.update(key=key, table=tab, label=label)
        if tab == "scaling":
            base.setdefault(key, r["collisions_per_cpu_s"])
            r["cost_vs_smallest"] = base[key] / r["collisions_per_cpu_s"]
        rows.append(r)
        _print_row(r, against.get((key, tab, n)))
    if ns.json:
        write_text_atomic(ns.json, json.dumps(rows, indent=2))
    return 0

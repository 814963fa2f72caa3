"""One-process A/B of two EDMD engine versions: collisions per CPU second, alternated stretches.

The old version is a copy of the package renamed ``hybridshear_base`` (so that both import in
one process), e.g. of main::

    mkdir -p /tmp/ab && git archive main hybridshear | tar -x -C /tmp/ab
    mv /tmp/ab/hybridshear /tmp/ab/hybridshear_base
    grep -rl hybridshear /tmp/ab/hybridshear_base --include=*.py | xargs sed -i \\
        's/\\bhybridshear\\b\\([.: ]\\)/hybridshear_base\\1/g; s/import hybridshear$/import hybridshear_base/'

Then ``python tools/edmd_ab.py --base /tmp/ab SCENES SIZES ROUNDS CHUNK [plain|measure|both]
[WARM]``: for every scene (bench.SCENES keys) and N, both versions are warmed up ``WARM``
collisions per particle, then ``ROUNDS`` stretches of ``CHUNK`` collisions alternate between them
(order reversed every round); printed are the medians, their ratio and the median of the paired
ratios, with the production accumulators off (plain), on (measure) or both.
"""
from __future__ import annotations

import argparse
import statistics as st
import sys
import time


def main() -> None:
    # (the docstring is the recipe for the old version: --help shows it)
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", required=True, help="directory holding hybridshear_base")
    p.add_argument("scenes", help="comma-separated keys of hybridshear.edmd.bench.SCENES")
    p.add_argument("sizes", help="comma-separated N (4k^3)")
    p.add_argument("rounds", type=int, help="alternated stretches per version")
    p.add_argument("chunk", type=int, help="collisions per stretch")
    p.add_argument("mode", nargs="?", default="both", choices=("plain", "measure", "both"),
                   help="production accumulators off, on, or both (default)")
    p.add_argument("warm", nargs="?", type=float, default=10.0,
                   help="warm-up, collisions per particle (default 10)")
    ns = p.parse_args()
    import math
    from pathlib import Path
    if not (Path(ns.base) / "hybridshear_base" / "__init__.py").is_file():
        p.error(f"--base {ns.base}: holds no hybridshear_base package; allowed a folder made as "
                f"this tool's docstring says")
    if ns.rounds < 1 or ns.chunk < 1:
        p.error(f"rounds={ns.rounds}, chunk={ns.chunk} are invalid: allowed integers >= 1")
    if not (math.isfinite(ns.warm) and ns.warm >= 0):
        p.error(f"warm={ns.warm} is invalid: allowed a finite number >= 0")
    from hybridshear.edmd import bench as B
    from hybridshear.errors import SceneError
    from hybridshear.scene import Scene
    bad = [k for k in ns.scenes.split(",") if k not in B.SCENES]
    if bad:
        p.error(f"scenes={ns.scenes!r} is invalid: allowed a list of {', '.join(B.SCENES)}")
    try:
        sizes = [int(x) for x in ns.sizes.split(",")]
        for n in sizes:
            Scene(n_particles=n, **B.SCENES["sheared"][1])
    except (ValueError, SceneError) as exc:
        p.error(f"sizes={ns.sizes!r} is invalid: {exc}")
    sys.path.insert(0, ns.base)
    import hybridshear.edmd.simulation as SN
    import hybridshear.scene as ScN
    import hybridshear_base.edmd.simulation as SB
    import hybridshear_base.scene as ScB
    modes = {"measure": (True,), "plain": (False,), "both": (False, True)}[ns.mode]
    for n in sizes:
        for key in ns.scenes.split(","):
            kw = B.SCENES[key][1]
            sims = {}
            for m in modes:
                for v, (S, Sc) in (("base", (SB, ScB)), ("new", (SN, ScN))):
                    sim = S.Simulation(Sc.Scene(n_particles=n, **kw))
                    sim.advance_collisions(int(ns.warm * n / 2))
                    if m:
                        sim.start_measuring()
                    sims[(v, m)] = sim
            r = {k: [] for k in sims}
            order = list(sims)
            for k in range(ns.rounds):
                for v in (order if k % 2 == 0 else order[::-1]):
                    c0 = time.process_time()
                    sims[v].advance_collisions(ns.chunk)
                    r[v].append(ns.chunk / (time.process_time() - c0))
            for m in modes:
                b, nw = st.median(r[("base", m)]), st.median(r[("new", m)])
                paired = st.median(a / c for a, c in zip(r[("new", m)], r[("base", m)]))
                print(f"{key:8s} N={n} {'production' if m else 'plain     '}: base {b:.4g}  new "
                      f"{nw:.4g} coll/cpu s  ratio of medians {nw / b:.3f}  median paired ratio "
                      f"{paired:.3f}", flush=True)
            if len(modes) == 2:
                for v in ("base", "new"):
                    a, q = st.median(r[(v, False)]), st.median(r[(v, True)])
                    print(f"{key:8s} N={n} {v}: production {1e9 / q:.0f} ns/coll, plain "
                          f"{1e9 / a:.0f} ns/coll (+{1e9 / q - 1e9 / a:.0f} ns)", flush=True)


if __name__ == "__main__":
    main()

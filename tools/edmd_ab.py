"""A/B of two EDMD engine versions: collisions per CPU second, alternated stretches, each
version in its own long-lived worker process.

The old version is a copy of the package renamed ``hybridshear_base``, e.g. of main::

    mkdir -p /tmp/ab && git archive main hybridshear | tar -x -C /tmp/ab
    mv /tmp/ab/hybridshear /tmp/ab/hybridshear_base
    grep -rl hybridshear /tmp/ab/hybridshear_base --include=*.py | xargs sed -i \\
        's/\\bhybridshear\\b\\([.: ]\\)/hybridshear_base\\1/g; s/import hybridshear$/import hybridshear_base/'

Then ``python tools/edmd_ab.py --base /tmp/ab SCENES SIZES ROUNDS CHUNK [plain|measure|both]
[WARM]``: for every scene (bench.SCENES keys) and N, both versions are warmed up ``WARM``
collisions per particle, then ``ROUNDS`` stretches of ``CHUNK`` collisions alternate between them
(order reversed every round, and ``--first`` chooses who starts); printed are the medians, their
ratio and the median of the paired ratios, with the production accumulators off (plain), on
(measure) or both.  ``--null`` compares the new version against itself (two workers of the
same code: the tool's own bias, 1.00 expected within noise).

Why two processes: in one process Numba's dispatcher caches the type of an argument by a
fingerprint, which for a namedtuple is its class *name*, field names and element types, not
the class itself.  The two copies' kernel containers (``layout.Particles`` …) have equal
fingerprints, so whichever copy calls a kernel first owns the cached types, and every call of
the other copy's kernels misses its compiled overload and is resolved again in Python
(0.35-1 ms a call against 0.01 ms).  One copy per process has nothing to confuse.  Only one
worker computes at a time (the parent waits for each stretch).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics as st
import subprocess
import sys
import time

#: the package each worker imports
PACKAGES = {"base": "hybridshear_base", "new": "hybridshear"}


def worker(pkg: str, base: str | None) -> None:
    """Serve one engine version over stdin/stdout, one JSON command a line: ``setup`` (build and
    warm a simulation per mode), ``run`` (one stretch; reply its CPU seconds), ``quit``."""
    import importlib
    if base:
        sys.path.insert(0, base)
    S = importlib.import_module(pkg + ".edmd.simulation")
    Sc = importlib.import_module(pkg + ".scene")
    B = importlib.import_module(pkg + ".edmd.bench")
    sims: dict = {}
    out = sys.stdout
    sys.stdout = sys.stderr  # nothing but replies on the pipe
    out.write(json.dumps({"ready": pkg}) + "\n")
    out.flush()
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd["do"] == "setup":
            sims.clear()
            kw = B.SCENES[cmd["scene"]][1]
            for m in cmd["modes"]:
                sim = S.Simulation(Sc.Scene(n_particles=cmd["n"], **kw))
                sim.advance_collisions(int(cmd["warm"] * cmd["n"] / 2))
                if m:
                    sim.start_measuring()
                sims[m] = sim
            reply = {"ok": True}
        elif cmd["do"] == "run":
            sim = sims[cmd["mode"]]
            c0 = time.process_time()
            sim.advance_collisions(cmd["chunk"])
            reply = {"cpu": time.process_time() - c0}
        else:
            break
        out.write(json.dumps(reply) + "\n")
        out.flush()


class Worker:
    """A worker process of one version (``tools/edmd_ab.py --worker``), under this process's
    niceness."""

    def __init__(self, pkg: str, base: str | None):
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", pkg]
        if base:
            cmd += ["--base", base]
        self.p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._read()

    def _read(self) -> dict:
        line = self.p.stdout.readline()
        if not line:
            raise SystemExit(f"edmd_ab: a worker ended (exit code {self.p.wait()})")
        return json.loads(line)

    def ask(self, **cmd) -> dict:
        self.p.stdin.write(json.dumps(cmd) + "\n")
        self.p.stdin.flush()
        return self._read()

    def close(self) -> None:
        try:
            self.p.stdin.write(json.dumps({"do": "quit"}) + "\n")
            self.p.stdin.close()
        except OSError:
            pass
        self.p.wait()


def main() -> None:
    # (the docstring is the recipe for the old version: --help shows it)
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", help="directory holding hybridshear_base")
    p.add_argument("--null", action="store_true",
                   help="both workers run the new version (the tool's bias; no --base needed)")
    p.add_argument("--first", choices=("base", "new"), default="base",
                   help="the worker started, set up and timed first (default base)")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    p.add_argument("scenes", nargs="?", help="comma-separated keys of hybridshear.edmd.bench.SCENES")
    p.add_argument("sizes", nargs="?", help="comma-separated N (4k^3)")
    p.add_argument("rounds", nargs="?", type=int, help="alternated stretches per version")
    p.add_argument("chunk", nargs="?", type=int, help="collisions per stretch")
    p.add_argument("mode", nargs="?", default="both", choices=("plain", "measure", "both"),
                   help="production accumulators off, on, or both (default)")
    p.add_argument("warm", nargs="?", type=float, default=10.0,
                   help="warm-up, collisions per particle (default 10)")
    ns = p.parse_args()
    if ns.worker:
        worker(ns.worker, ns.base)
        return
    import math
    from pathlib import Path
    if ns.scenes is None or ns.sizes is None or ns.rounds is None or ns.chunk is None:
        p.error("scenes, sizes, rounds and chunk are required: allowed as in --help")
    if not ns.null and not (ns.base and (Path(ns.base) / "hybridshear_base" / "__init__.py")
                            .is_file()):
        p.error(f"--base {ns.base}: holds no hybridshear_base package; allowed a folder made as "
                f"this tool's docstring says (or --null)")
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
    modes = {"measure": [True], "plain": [False], "both": [False, True]}[ns.mode]
    versions = ["base", "new"] if ns.first == "base" else ["new", "base"]
    workers = {v: Worker(PACKAGES["new" if ns.null else v], None if ns.null else ns.base)
               for v in versions}
    if ns.null:
        print("null A/B: both workers run the new version", flush=True)
    try:
        for n in sizes:
            for key in ns.scenes.split(","):
                for v in versions:
                    workers[v].ask(do="setup", scene=key, n=n, modes=modes, warm=ns.warm)
                order = [(v, m) for m in modes for v in versions]
                r: dict = {k: [] for k in order}
                for k in range(ns.rounds):
                    for v, m in (order if k % 2 == 0 else order[::-1]):
                        cpu = workers[v].ask(do="run", mode=m, chunk=ns.chunk)["cpu"]
                        r[(v, m)].append(ns.chunk / max(cpu, 1e-9))
                for m in modes:
                    b, nw = st.median(r[("base", m)]), st.median(r[("new", m)])
                    paired = st.median(a / c for a, c in zip(r[("new", m)], r[("base", m)]))
                    print(f"{key:8s} N={n} {'production' if m else 'plain     '}: base {b:.4g}  "
                          f"new {nw:.4g} coll/cpu s  ratio of medians {nw / b:.3f}  median "
                          f"paired ratio {paired:.3f}", flush=True)
                if len(modes) == 2:
                    for v in ("base", "new"):
                        a, q = st.median(r[(v, False)]), st.median(r[(v, True)])
                        print(f"{key:8s} N={n} {v}: production {1e9 / q:.0f} ns/coll, plain "
                              f"{1e9 / a:.0f} ns/coll (+{1e9 / q - 1e9 / a:.0f} ns)", flush=True)
    finally:
        for w in workers.values():
            w.close()


if __name__ == "__main__":
    main()

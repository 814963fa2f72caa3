"""Fuzz the command line: scenes × run flags × resume flags × output paths, with signals and kills.

Each case is one ``hybridshear …`` invocation as a user would type it, in its own scratch folder,
drawn from a seeded generator (:func:`make_case`).  A case may set up input files first (copies of
real fixtures, or corrupted ones), and may send SIGINT, SIGTERM or SIGKILL at a random time; after
SIGINT or SIGKILL of an EDMD run with a checkpoint it resumes (a second invocation).

Every invocation is classified: a Python traceback on stderr, a run longer than ``--wall-limit``
(killed then), an exit by a signal the harness did not send, an ``ok`` result document that the
package's own checks (:func:`hybridshear.checks.judge` with the method's check groups) reject, a
special file (device) replaced by a regular file, a temporary file left beside an output, or a new
file whose mode does not follow the umask are failures; the exit code gives the outcome (0 ok,
0 warning, 2 refused, 128+signal interrupted, other).

Speed: the parent imports hybridshear and warms the compiled kernels once (by building the
fixtures in-process), then forks a child per invocation that calls the console-script entry
(``hybridshear.cli:main``) with the default signal handlers of a fresh interpreter and stdout and
stderr redirected to files.  ``--subprocess-share`` of the cases (and a few of every signal class)
run as genuine ``python -m hybridshear`` subprocesses instead, to show that the harness matches.

    nice -n 10 python tools/fuzz.py --seed 1 --cases 3000 --out /tmp/fuzz/run1
    python tools/fuzz.py --seed 1 --cases 3000 --out /tmp/fuzz/again --only 1234   # one case

The report is ``OUT/report.json`` (counts, and per failure the case and a reproduction line);
each case's folder ``OUT/cases/NNNNN`` keeps its stdout and stderr when it failed.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import pwd
import random
import re
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import time
import traceback
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

TRACEBACK = "Traceback (most recent call last)"
SIGNALS = {"INT": signal.SIGINT, "TERM": signal.SIGTERM, "KILL": signal.SIGKILL}
TMP_RE = re.compile(r"(^\..+\.tmp$)|(\.tmp$)|(\.tmp\.)")
REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------------- the cases
@dataclass
class Step:
    """One invocation of a case: argv after ``hybridshear``, and an optional signal."""
    argv: list[str]
    signal: str | None = None  # INT, TERM, KILL
    delay: float = 0.0         # seconds after the start


@dataclass
class Case:
    id: int
    command: str
    kind: str                  # what the generator drew (for the report)
    setup: list[list[str]]     # actions run in the case folder before the steps
    steps: list[Step]
    mode: str = "fork"         # fork | subprocess
    umask: int = 0o022
    user: str = "self"         # self | nobody (read-only folders mean something only then)
    tags: list[str] = field(default_factory=list)


#: scene values across the parameter space: valid, edge and invalid (as typed on a command line)
PHI = ["0", "1e-9", "0.001", "0.05", "0.1", "0.3", "0.45", "0.5", "0.55", "0.6", "0.62", "0.63",
       "0.6399", "0.64", "0.65", "0.7", "-0.1", "nan", "inf", "abc", "", "1e308", "0.5x", "1/2"]
PHI_OK = ["0.05", "0.1", "0.3", "0.4", "0.5", "0.55", "0.6", "0.62"]
E_N = ["0", "0.01", "0.1", "0.5", "0.7", "0.9", "0.98", "0.99", "1", "1.0", "1.01", "2", "-0.5",
       "nan", "NaN", "inf", "x", ""]
E_N_OK = ["0.01", "0.5", "0.7", "0.9", "0.98", "1"]
E_T = ["-1", "-1.0", "-0.5", "0", "0.3", "0.5", "0.99", "1", "-1.01", "1.5", "nan", "q"]
GAMMA = ["0", "1e-12", "1e-6", "0.01", "1", "2.5", "1000", "1e6", "1e7", "-1", "nan", "inf", "z"]
N_SMALL = ["32", "32", "32", "32", "32", "108"]
N_BAD = ["0", "1", "2", "31", "33", "64", "-5", "1.5", "ten", "4000000000", "1e3",
         "9223372036854775808", "500"]
RUN = ["0", "1", "2", "5", "10", "1e9", "-1", "nan", "inf", "0.5", "1e-9", "x"]
BLOCKS = ["1", "2", "3", "4", "5", "20", "10000", "0", "-2", "2.5", "a"]
SEEDS = ["0", "1", "7", "-1", "9223372036854775807", "9223372036854775808", "s"]
GUARDS = ["none", "tc", "velocity", "bogus", ""]
UMASKS = [0o022, 0o022, 0o077, 0o002, 0o027]


class Gen:
    """The seeded generator of cases; ``make(i)`` depends only on (seed, i)."""

    def __init__(self, seed: int):
        self.seed = seed

    def make(self, i: int) -> Case:
        r = random.Random(f"{self.seed}:{i}")
        self.r = r
        self.setup: list[list[str]] = []
        self.tags: list[str] = []
        kinds = [("edmd", 24), ("edmd_resume", 10), ("edmd_signal", 6), ("run", 9), ("dsmc", 11),
                 ("dsmc_signal", 3), ("theory", 8), ("lammps", 5), ("analyze", 7), ("table", 5),
                 ("plan", 5), ("sweep", 3), ("misc", 2)]
        kind = r.choices([k for k, _ in kinds], [w for _, w in kinds])[0]
        steps = getattr(self, "_" + kind)()
        command = steps[0].argv[0] if steps[0].argv else "(none)"
        user = "self"
        if os.geteuid() == 0 and (r.random() < 0.25 or "needs_nobody" in self.tags):
            user = "nobody"
        if kind == "sweep":
            # a sweep starts Dask workers, fresh interpreters that import numpy, distributed, …
            # from this interpreter's site-packages (here under /root, unreadable by nobody):
            # as nobody it tests this machine's install, not the package (4 "tracebacks" of
            # seed 2026 were that).  Without Dask the sweep's one line is a unit test.
            user = "self"
        mode = "subprocess" if r.random() < SUBPROCESS_SHARE else "fork"
        if any(s.signal for s in steps) and r.random() < SIGNAL_SUBPROCESS_SHARE:
            mode = "subprocess"
        if mode == "subprocess" and user == "nobody":  # nobody cannot exec this interpreter
            mode = "fork" if "needs_nobody" in self.tags else mode
            user = "self" if mode == "subprocess" else user
        if mode == "subprocess":
            # a fresh interpreter needs ~0.5 s (idle machine) before hybridshear's code runs: a
            # signal then meets Python's own start-up, not the package; later ones are the test
            for s in steps:
                if s.signal:
                    s.delay = round(max(s.delay, 1.5) + 1.0, 2)
        return Case(i, command, kind, self.setup, steps, mode, r.choice(UMASKS), user, self.tags)

    # helpers
    def pick(self, seq):
        return self.r.choice(seq)

    def maybe(self, p: float) -> bool:
        return self.r.random() < p

    def flag(self, argv: list[str], name: str, values, p: float = 0.5) -> None:
        if self.maybe(p):
            argv += [name, self.pick(values)]

    def out_path(self, what: str, kind: str | None = None) -> str:
        """An output path of one of many kinds; sets up what it needs."""
        kinds = ["file"] * 22 + ["-", "/dev/null", "/dev/full", "nullclone", "fullclone", "dir",
                                 "rodir", "loop", "noparent", "fileparent", "dangling", "long",
                                 "existing", "symlink", "space name"]
        k = kind or self.pick(kinds)
        self.tags.append(f"{what}:{k}")
        ext = {"json": ".json", "h5md": ".h5md", "ck": ".ck", "csv": ".csv"}.get(what, "")
        if k == "file":
            return f"out{ext}"
        if k in ("-", "/dev/null", "/dev/full"):
            if k.startswith("/dev"):
                self.tags.append("needs_nobody")
            return k
        if k == "nullclone":
            self.setup.append(["mknod", "nullclone", "1", "3"])
            self.setup.append(["chmod", "nullclone", "666"])
            return "nullclone"
        if k == "fullclone":
            self.setup.append(["mknod", "fullclone", "1", "7"])
            self.setup.append(["chmod", "fullclone", "666"])
            return "fullclone"
        if k == "dir":
            self.setup.append(["mkdir", "adir"])
            return "adir"
        if k == "rodir":
            self.setup.append(["mkdir", "ro"])
            self.setup.append(["chmod", "ro", "555"])
            self.tags.append("needs_nobody")
            return f"ro/out{ext}"
        if k == "loop":
            self.setup.append(["symlink", "loopb", "loopa"])
            self.setup.append(["symlink", "loopa", "loopb"])
            return "loopa"
        if k == "noparent":
            return f"new/deeper/out{ext}"
        if k == "fileparent":
            self.setup.append(["write", "plain.txt", "x"])
            return f"plain.txt/out{ext}"
        if k == "dangling":
            self.setup.append(["symlink", "target_missing/x" + ext, "dangle" + ext])
            return "dangle" + ext
        if k == "long":
            return "L" * 300 + ext
        if k == "existing":
            self.setup.append(["write", f"old{ext}", "old content\n"])
            self.setup.append(["chmod", f"old{ext}", "640"])
            return f"old{ext}"
        if k == "symlink":
            self.setup.append(["write", f"real{ext}", ""])
            self.setup.append(["symlink", f"real{ext}", f"link{ext}"])
            return f"link{ext}"
        return f"my out{ext}"

    def fixture(self, name: str, as_name: str | None = None) -> str:
        as_name = as_name or name
        self.setup.append(["copy", name, as_name])
        return as_name

    def corrupt(self, name: str, how: str | None = None) -> str:
        """A corrupted copy of a fixture (or a file of another kind)."""
        how = how or self.pick(["empty", "truncate", "garbage", "foreign_json", "null", "number",
                                "flip", "dir", "missing", "other"])
        self.tags.append(f"corrupt:{how}")
        dst = "bad_" + name
        if how == "empty":
            self.setup.append(["write", dst, ""])
        elif how == "truncate":
            self.setup.append(["truncate", name, dst, str(self.r.choice([0.1, 0.5, 0.9, 0.99]))])
        elif how == "garbage":
            self.setup.append(["write", dst, "\x00\x89PNG garbage {]\n" * 20])
        elif how == "foreign_json":
            self.setup.append(["write", dst, json.dumps({"schema": "other/1", "phi": 0.5})])
        elif how == "null":
            self.setup.append(["write", dst, "null"])
        elif how == "number":
            self.setup.append(["write", dst, "42"])
        elif how == "flip":
            self.setup.append(["flip", name, dst, str(self.r.randrange(1 << 30))])
        elif how == "dir":
            self.setup.append(["mkdir", dst])
        elif how == "other":
            other = self.pick(["A.json", "dsmc.json", "A.h5md", "ck_plain.ck", "scene.toml"])
            self.setup.append(["copy", other, dst])
        return dst

    def edmd_scene(self, argv: list[str], wild: float | None = None) -> None:
        """Scene flags of a small EDMD run: in 45 % of the cases each value has a 15 % chance of
        being off-range or ill-typed (else all are valid)."""
        w = (0.15 if self.maybe(0.45) else 0.0) if wild is None else wild
        bad = lambda: self.maybe(w)  # noqa: E731
        argv += ["--phi", self.pick(PHI if bad() else PHI_OK)]
        argv += ["--e-n", self.pick(E_N if bad() else E_N_OK)]
        if self.maybe(0.4):
            argv += ["--e-t", self.pick(E_T if bad() else ["-1", "0", "0.5", "1", "-0.5"])]
        argv += ["--n-particles", self.pick(N_BAD if bad() else N_SMALL)]
        self.flag(argv, "--shear-rate", GAMMA if bad() else ["0", "1", "0.5", "2", "1e-6"], 0.4)
        argv += ["--equilibrate", self.pick(RUN if bad() else ["0", "1", "2", "5"])]
        argv += ["--produce", self.pick(RUN if bad() else ["1", "2", "4", "5", "10"])]
        self.flag(argv, "--n-blocks", BLOCKS if bad() else ["2", "4", "5"], 0.6)
        self.flag(argv, "--seed", SEEDS if bad() else ["0", "1", "7"], 0.3)
        self.flag(argv, "--collapse-guard", GUARDS if bad() else ["none", "tc", "velocity"], 0.2)
        self.flag(argv, "--tc-time", ["0", "2", "nan"] if bad() else ["1e-7", "1e-3", "1"], 0.1)
        self.flag(argv, "--v0", ["0", "11"] if bad() else ["0.001", "1"], 0.05)
        self.flag(argv, "--inertia", ["0", "0.3"] if bad() else ["0.1", "0.25", "1e-6"], 0.1)
        if self.maybe(0.06):
            argv += ["--drive", self.pick(["antidrag", "none", "bgk", "x"])]
            argv += ["--shear-rate", "0"]
            self.flag(argv, "--drive-interval", ["0.1", "1", "0", "11"], 0.4)
            self.flag(argv, "--lambda-end", ["0", "0.5", "2", "-1"], 0.4)
        if self.maybe(0.03):
            argv += [self.pick(["--ph", "--phi=0.5", "--unknown", "--e_n", "--n-particle"]),
                     "0.5"]

    def guard_cost(self, argv: list[str], flag: str, cap: float) -> bool:
        """True if a run length in argv is huge (so that the case needs a signal to end)."""
        try:
            v = float(argv[argv.index(flag) + 1])
        except (ValueError, IndexError):
            return False
        return math.isfinite(v) and v > cap

    def tiny(self, argv: list[str], flag: str, floor: float = 1e-3) -> bool:
        """True if a step-size flag is so small that the run is effectively endless."""
        try:
            v = float(argv[argv.index(flag) + 1])
        except (ValueError, IndexError):
            return False
        return 0 < v < floor

    def with_signal(self, argv: list[str], force: bool = False, resume: bool = True) -> list[Step]:
        """Maybe (or surely) interrupt the step; after INT/KILL of an EDMD run with a checkpoint,
        resume it."""
        if not force and not self.maybe(0.08):
            return [Step(argv)]
        sig = self.pick(["INT", "TERM", "KILL"])
        self.tags.append(f"signal:{sig}")
        steps = [Step(argv, sig, round(self.r.uniform(0.05, 2.0), 2))]
        if resume and sig in ("INT", "KILL") and "--checkpoint" in argv and argv[0] == "edmd":
            ck = argv[argv.index("--checkpoint") + 1]
            again = ["edmd", "--resume", ck, "--quiet"]
            if "--json" in argv:
                again += ["--json", argv[argv.index("--json") + 1]] if self.maybe(0.5) else []
            self.resume_flags(again, done_lengths=False)
            if self.guard_cost(argv + again, "--produce", 300) and "--produce" not in again[4:] \
                    or self.guard_cost(again, "--produce", 300):
                steps.append(Step(again, self.pick(["INT", "TERM"]),
                                  round(self.r.uniform(0.5, 3.0), 2)))
            else:
                steps.append(Step(again))
        return steps

    def resume_flags(self, argv: list[str], done_lengths: bool = True) -> None:
        self.flag(argv, "--produce", ["1", "5", "10", "20", "30", "40", "1e9", "0", "nan"], 0.3)
        self.flag(argv, "--equilibrate", ["0", "1", "2", "5", "50"], 0.2)
        self.flag(argv, "--n-blocks", ["2", "4", "5", "8", "40", "1"], 0.2)
        self.flag(argv, "--collapse-guard", ["none", "tc", "velocity"], 0.1)
        self.flag(argv, "--tc-time", ["1e-6", "0.5"], 0.05)
        self.flag(argv, "--frame-every", ["0.5", "0.25", "1", "0"], 0.15)
        self.flag(argv, "--checkpoint-every", ["1", "2", "100", "0"], 0.15)
        if self.maybe(0.1):
            argv += ["--h5md", self.pick(["A.h5md", "other.h5md", "new.h5md"])]
        if self.maybe(0.06):
            argv += ["--scene", self.fixture("scene.toml")]
        if self.maybe(0.06):
            argv += [self.pick(["--phi", "--e-n", "--n-particles", "--seed", "--shear-rate",
                                "--e-t"]), self.pick(["0.4", "0.8", "64", "3", "2", "0.5"])]
        if self.maybe(0.04):
            argv += ["--start-h5md", self.fixture("A.h5md")]
        if self.maybe(0.04):
            argv += ["--drive", "antidrag"]

    # ----------------------------------------------------------------------- case kinds
    def _edmd(self) -> list[Step]:
        argv = ["edmd"]
        self.edmd_scene(argv)
        argv += ["--quiet"] if self.maybe(0.8) else ["--progress"]
        if self.maybe(0.7):
            argv += ["--json", self.out_path("json")]
        if self.maybe(0.25):
            h5 = self.out_path("h5md", None if self.maybe(0.5) else "file")
            if self.maybe(0.2):
                h5 = self.fixture(self.pick(["A.h5md", "other.h5md"]), "exists.h5md")
                self.flag(argv, "--overwrite", [], 0.0)
                if self.maybe(0.4):
                    argv.append("--overwrite")
            argv += ["--h5md", h5]
            self.flag(argv, "--frame-every", ["0.5", "1", "0.1", "1e-9", "0", "-1", "1e9"], 0.85)
        if self.maybe(0.25):
            argv += ["--checkpoint", self.out_path("ck")]
            self.flag(argv, "--checkpoint-every", ["0.5", "1", "5", "0", "1e-9"], 0.5)
        if self.maybe(0.08):  # two outputs colliding
            same = "same.out"
            argv += [self.pick(["--json", "--h5md", "--checkpoint"]), same,
                     self.pick(["--json", "--h5md", "--checkpoint"]), same]
            self.tags.append("collide")
        if self.maybe(0.08):
            argv += ["--scene", self.fixture("scene.toml") if self.maybe(0.5)
                     else self.corrupt("scene.toml", self.pick(["empty", "garbage", "truncate",
                                                                "missing", "dir", "other"]))]
        if self.maybe(0.04):
            argv += ["--scene", self.badtoml()]
        if self.maybe(0.06):
            argv += ["--start-h5md", self.fixture("A.h5md") if self.maybe(0.5)
                     else self.corrupt("A.h5md")]
            self.flag(argv, "--start-frame", ["0", "-1", "3", "999", "-999", "x"], 0.5)
        if self.guard_cost(argv, "--produce", 50) or self.guard_cost(argv, "--equilibrate", 50):
            return self.with_signal(argv, force=True, resume=False)
        return self.with_signal(argv)

    def badtoml(self) -> str:
        text = self.pick(['phi = "abc"\n', 'phi = 0.5\nbogus_key = 3\n', 'n_particles = 1.5\n',
                          '[scene]\nphi = 0.5\n', 'phi = 0.5\nphi = 0.4\n', 'e_n = nan\n',
                          'phi = 0.5\nn_particles = 32\nproduce = 2\nequilibrate = 0\n'
                          'method = "dsmc"\n', 'seed = -1\n', 'phi = [0.5]\n', '= =\n'])
        self.setup.append(["write", "bad.toml", text])
        return "bad.toml"

    def _edmd_resume(self) -> list[Step]:
        ck = self.fixture(self.pick(["ck_h5.ck", "ck_plain.ck", "ck_h5.ck"]), "run.ck")
        if self.maybe(0.5):
            self.fixture("A.h5md")  # the trajectory the checkpoint remembers, by relative path
        if self.maybe(0.15):
            ck = self.corrupt("ck_plain.ck")
        argv = ["edmd", "--resume", ck, "--quiet"]
        if self.maybe(0.6):
            argv += ["--json", self.out_path("json")]
        if self.maybe(0.3):
            argv += ["--checkpoint", self.pick([ck, self.out_path("ck")])]
        self.resume_flags(argv)
        if self.guard_cost(argv, "--produce", 60) or self.guard_cost(argv, "--equilibrate", 60):
            return self.with_signal(argv, force=True, resume=False)
        return self.with_signal(argv)

    def _edmd_signal(self) -> list[Step]:
        argv = ["edmd", "--phi", self.pick(["0.3", "0.5", "0.55"]), "--e-n",
                self.pick(["0.7", "0.9", "0.98"]), "--n-particles", self.pick(["32", "32", "108"]),
                "--equilibrate", self.pick(["0", "5", "20"]), "--produce",
                self.pick(["50", "100", "200", "1000", "1e6"]), "--n-blocks", "4", "--quiet"]
        self.flag(argv, "--e-t", ["0.5", "0", "-0.5"], 0.3)
        self.flag(argv, "--shear-rate", ["0"], 0.15)
        argv += ["--checkpoint", "run.ck", "--checkpoint-every", self.pick(["2", "5", "20"])]
        argv += ["--json", "out.json"]
        if self.maybe(0.4):
            argv += ["--h5md", "traj.h5md", "--frame-every", self.pick(["1", "2"])]
        return self.with_signal(argv, force=True)

    def _run(self) -> list[Step]:
        argv = ["run", "--method", self.pick(["auto", "edmd", "dsmc", "theory", "auto", "lammps"])]
        m = argv[-1]
        argv += ["--phi", self.pick(PHI_OK + PHI[:6] if not self.maybe(0.2) else PHI)]
        argv += ["--e-n", self.pick(E_N_OK if not self.maybe(0.2) else E_N)]
        self.flag(argv, "--e-t", E_T, 0.3)
        argv += ["--observable", self.pick(["T", "pressure", "shear_stress", "nu", "D", "x"])]
        self.flag(argv, "--tolerance", ["0.01", "0.5", "1", "0", "-1", "nan", "1e-9"], 0.5)
        dry = self.maybe(0.45)
        if dry:
            argv.append("--dry-run")
        else:
            argv += ["--max-cpu", self.pick(["0.01", "5", "20", "1e9"])] if self.maybe(0.5) else []
            argv += ["--n-particles", self.pick(["32", "64", "108"] if m != "dsmc"
                                                else ["100", "200", "500"])]
            if m == "lammps":
                argv += ["--produce-strain", "0.2", "--equilibrate-strain", "0",
                         "--stiffness", "1000", "--dt-fraction", "10"]
            else:
                argv += ["--equilibrate", self.pick(["0", "1", "2"]),
                         "--produce", self.pick(["2", "5", "10"]), "--n-blocks", "4"]
            self.flag(argv, "--shear-rate", GAMMA, 0.2)
            self.flag(argv, "--seed", SEEDS, 0.2)
        argv += ["--quiet"]
        if self.maybe(0.6):
            argv += ["--json", self.out_path("json")]
        self.flag(argv, "--model", [self.corrupt("plan_model.json")], 0.05)
        return self.with_signal(argv)

    def _dsmc(self) -> list[Step]:
        argv = ["dsmc"]
        wild = 0.15 if self.maybe(0.45) else 0.0
        argv += ["--phi", self.pick(PHI_OK[:4] + ["0.5"] if not self.maybe(wild) else PHI)]
        argv += ["--e-n", self.pick(E_N_OK if not self.maybe(wild) else E_N)]
        argv += ["--n-particles", self.pick(["2", "3", "50", "100", "333", "500"]
                                            if not self.maybe(wild / 2) else N_BAD)]
        self.flag(argv, "--shear-rate", GAMMA if self.maybe(wild) else ["0", "1", "0.1"], 0.4)
        argv += ["--drive", self.pick(["antidrag", "bgk", "none", "none", "x"])]
        argv += ["--equilibrate", self.pick(["0", "1", "5"] if not self.maybe(0.1) else RUN)]
        argv += ["--produce", self.pick(["1", "5", "10"] if not self.maybe(0.1) else RUN)]
        self.flag(argv, "--n-blocks", BLOCKS if self.maybe(wild) else ["2", "4"], 0.5)
        self.flag(argv, "--dt", ["0.1", "0.5", "1", "1e-9", "0", "2", "nan"], 0.4)
        self.flag(argv, "--n-replicas", ["1", "2", "3", "0", "10001"], 0.2)
        self.flag(argv, "--max-collisions", ["1", "10", "50", "0", "1e9"], 0.4)
        self.flag(argv, "--lambda-start", ["0", "0.5", "2", "-1", "11"], 0.15)
        self.flag(argv, "--lambda-window", ["0", "0.1", "1"], 0.1)
        self.flag(argv, "--lambda-end", ["0", "0.01", "0.5", "5"], 0.15)
        self.flag(argv, "--seed", SEEDS, 0.2)
        argv += ["--quiet"]
        if self.maybe(0.7):
            argv += ["--json", self.out_path("json")]
        if self.maybe(0.2):
            argv += ["--series", self.out_path("csv")]
        if self.maybe(0.05):
            argv += ["--scene", self.badtoml()]
        huge = (self.guard_cost(argv, "--produce", 50) or self.guard_cost(argv, "--equilibrate", 50)
                or self.guard_cost(argv, "--max-collisions", 1000) or self.tiny(argv, "--dt"))
        return self.with_signal(argv, force=huge)

    def _dsmc_signal(self) -> list[Step]:
        argv = ["dsmc", "--phi", self.pick(["0.1", "0.3"]), "--e-n", self.pick(["0.7", "0.9"]),
                "--n-particles", self.pick(["500", "2000"]), "--drive",
                self.pick(["antidrag", "none"]), "--equilibrate", "5", "--produce",
                self.pick(["200", "1000", "1e6"]), "--max-collisions", "1e6", "--quiet",
                "--json", "out.json"]
        return self.with_signal(argv, force=True)

    def _theory(self) -> list[Step]:
        what = self.pick(["eta", "thresholds", "usf", "eta", "usf", "thresholds", "bogus"])
        argv = ["theory", what]
        self.flag(argv, "--e-n", E_N if self.maybe(0.3) else E_N_OK, 0.8)
        if what != "thresholds":
            self.flag(argv, "--phi", PHI if self.maybe(0.3) else PHI_OK + ["0", "0.63"], 0.8)
        self.flag(argv, "--drive", ["antidrag", "bgk", "none", "x"], 0.3)
        if what == "usf":
            self.flag(argv, "--closure", ["gaussian", "grad", "x"], 0.4)
        if self.maybe(0.5):
            argv.append("--json")
            if self.maybe(0.8):
                argv.append(self.out_path("json"))
        return [Step(argv)]

    def _lammps(self) -> list[Step]:
        argv = ["lammps"]
        self.flag(argv, "--phi", PHI_OK if not self.maybe(0.3) else PHI, 0.8)
        self.flag(argv, "--e-n", E_N_OK if not self.maybe(0.3) else E_N, 0.7)
        self.flag(argv, "--e-t", E_T, 0.3)
        self.flag(argv, "--n-particles", N_SMALL + N_BAD[:4], 0.7)
        self.flag(argv, "--stiffness", ["1", "1000", "1e5", "1e12", "0", "1e13"], 0.3)
        self.flag(argv, "--produce-strain", ["0.1", "1", "0", "1e6"], 0.3)
        self.flag(argv, "--dt-fraction", ["1", "10", "50", "0.5"], 0.2)
        self.flag(argv, "--dt", ["0", "1e-4", "1", "2"], 0.2)
        self.flag(argv, "--shear-rate", GAMMA, 0.2)
        self.flag(argv, "--friction", ["1", "1e4", "0"], 0.1)
        how = self.pick(["deck", "deck", "deck", "import", "dump"])
        if how == "deck":
            argv += ["--write-deck", self.pick(["deck", "deck", "adir", "new/deck", "plain.txt",
                                                "ro/deck", "-", "/dev/null", "loopa"])]
            if argv[-1] == "adir":
                self.setup.append(["mkdir", "adir"])
            if argv[-1] == "plain.txt":
                self.setup.append(["write", "plain.txt", "x"])
            if argv[-1] == "ro/deck":
                self.setup.append(["mkdir", "ro"])
                self.setup.append(["chmod", "ro", "555"])
                self.tags.append("needs_nobody")
            if argv[-1] == "loopa":
                self.setup.append(["symlink", "loopb", "loopa"])
                self.setup.append(["symlink", "loopa", "loopb"])
            if argv[-1] == "/dev/null":
                self.tags.append("needs_nobody")
            if self.maybe(0.3):
                argv += ["--dump", self.out_path("dump")]
            if self.maybe(0.2):
                argv += ["--json", self.out_path("json")]
        elif how == "import":
            d = self.pick(["deck", "adir", "missing", "plain.txt"])
            if d == "deck":
                self.fixture("deck")
            elif d == "adir":
                self.setup.append(["mkdir", "adir"])
            elif d == "plain.txt":
                self.setup.append(["write", "plain.txt", "x"])
            argv += ["--import", d]
            if self.maybe(0.6):
                argv += ["--json", self.out_path("json")]
        else:  # a flag combination that must be refused or run; only cheap ones run
            argv += ["--dump", self.out_path("dump"), "--dump-strain", self.pick(["0", "-1", "x"])]
        argv += ["--quiet"]
        return [Step(argv)]

    def _analyze(self) -> list[Step]:
        src = self.pick(["A.h5md", "A.h5md", "A.h5md", "bad", "missing", "A.json", "dump"])
        if src == "A.h5md":
            traj = self.fixture("A.h5md")
        elif src == "bad":
            traj = self.corrupt("A.h5md", self.pick(["empty", "truncate", "garbage", "flip",
                                                     "dir", "other"]))
        elif src == "dump":
            self.setup.append(["write", "x.dump", self.pick([
                "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS xy xz yz pp pp pp\n"
                "0 1 0\n0 1 0\n0 1 0\nITEM: ATOMS id x y z\n",
                "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5"
                "\n0 5\nITEM: ATOMS id type x y z vx vy vz\n1 1 nan 1 1 0 0 0\n1 1 2 2 2 0 0 0\n",
                "garbage\n"])])
            traj = "x.dump"
        elif src == "missing":
            traj = "nothere.h5md"
        else:
            traj = self.fixture("A.json")
        argv = ["analyze", traj]
        self.flag(argv, "--what", ["msd", "isf", "vacf", "order", "profiles", "msd,vacf", "bogus",
                                   "", "msd,msd"], 0.5)
        self.flag(argv, "--start", ["0", "1", "5", "-1", "1000", "x"], 0.2)
        self.flag(argv, "--stop", ["0", "3", "-1", "1000"], 0.15)
        self.flag(argv, "--step", ["1", "2", "0", "-1"], 0.15)
        self.flag(argv, "--n-blocks", ["1", "2", "5", "0", "100"], 0.2)
        self.flag(argv, "--fit-range", ["0.1,0.5", "1,0.5", "x", "0,0", "-1,2"], 0.1)
        self.flag(argv, "--isf-multiples", ["1", "1,2", "0", "-1", "x"], 0.1)
        self.flag(argv, "--cutoff", ["1.1", "0", "-1", "100", "nan"], 0.1)
        self.flag(argv, "--order-frames", ["1", "5", "0", "-3"], 0.1)
        self.flag(argv, "--bins", ["1", "5", "0", "1000"], 0.1)
        self.flag(argv, "--dt", ["0.001", "0", "-1"], 0.05)
        self.flag(argv, "--shear-rate", ["1", "0", "-1"], 0.05)
        argv.append("--quiet")
        if self.maybe(0.6):
            argv += ["--json", self.out_path("json")]
        if self.maybe(0.08):
            argv += ["--plot", self.pick(["plots", "plain.txt", "ro/plots", "/dev/null"])]
            if argv[-1] == "plain.txt":
                self.setup.append(["write", "plain.txt", "x"])
            if argv[-1] == "ro/plots":
                self.setup += [["mkdir", "ro"], ["chmod", "ro", "555"]]
                self.tags.append("needs_nobody")
        return self.with_signal(argv, resume=False)

    def _table(self) -> list[Step]:
        store = self.fixture("store")
        how = self.pick(["plain", "plain", "null", "number", "truncate", "garbage", "swap",
                         "foreign_json", "empty", "emptydir", "file", "missing", "ro"])
        self.tags.append(f"store:{how}")
        if how in ("null", "number", "truncate", "garbage", "foreign_json", "empty", "swap"):
            self.setup.append(["storedoc", "store", how])
        elif how == "emptydir":
            self.setup.append(["mkdir", "empty_store"])
            store = "empty_store"
        elif how == "file":
            store = self.fixture("A.json")
        elif how == "missing":
            store = "nostore"
        elif how == "ro":
            self.setup.append(["chmod", "store", "555"])
            self.tags.append("needs_nobody")
        argv = ["table", store]
        if self.maybe(0.6):
            argv += ["-o", self.out_path("csv")]
        return [Step(argv)]

    def _plan(self) -> list[Step]:
        argv = ["plan", "--phi", self.pick(PHI_OK + PHI), "--e-n", self.pick(E_N_OK + E_N)]
        self.flag(argv, "--e-t", E_T, 0.4)
        argv += ["--observable", self.pick(["T", "pressure", "shear_stress", "nu", "D", "q"])]
        self.flag(argv, "--tolerance", ["0.01", "0.1", "1", "0", "-1", "nan", "1e-12", "10"], 0.6)
        if self.maybe(0.3):
            argv.append("--json")
        if self.maybe(0.1):
            argv += ["--model", self.corrupt("plan_model.json")]
        if self.maybe(0.08):
            argv += ["--refit", self.pick([self.fixture("plan_speed_accuracy.csv"),
                                           self.corrupt("plan_speed_accuracy.csv")])]
            if self.maybe(0.5):
                argv += ["--write-model", self.out_path("json")]
        return [Step(argv)]

    def _sweep(self) -> list[Step]:
        store = self.fixture("store") if self.maybe(0.6) else "newstore"
        argv = ["sweep", "--store", store, "--method", self.pick(["edmd", "dsmc", "edmd",
                                                                  "lammps"])]
        real = self.maybe(0.25) and store == "store"
        if real:  # the points already in the fixture store: nothing to compute
            argv += ["--phi", "0.3,0.4", "--e-n", "0.9", "--n-particles", "32", "--equilibrate",
                     "2", "--produce", "10", "--n-blocks", "4", "--workers", "1"]
            argv[argv.index("--method") + 1] = "edmd"
            if self.maybe(0.3):
                self.setup.append(["storedoc", "store", self.pick(["null", "truncate", "swap",
                                                                   "garbage"])])
                return [Step(argv + ["--quiet", "--dry-run"])]
        else:
            argv += ["--phi", self.pick(["0.3", "0.3,0.4", "0.1:0.5:0.1", "0.5:0.1:0.1", "x",
                                         "0.3,,0.4", "0.7", "nan", "0:0:0"])]
            argv += ["--e-n", self.pick(["0.9", "0.5,0.9", "1.5", "0.9:0.9:0"])]
            self.flag(argv, "--n-particles", ["32", "32,108", "2", "x"], 0.6)
            self.flag(argv, "--produce", ["5", "1e9", "0"], 0.4)
            self.flag(argv, "--workers", ["1", "0", "-1", "x"], 0.3)
            self.flag(argv, "--checkpoint-every", ["1", "0", "x"], 0.1)
            argv.append("--dry-run")
        if self.maybe(0.05):
            argv.insert(1, self.pick([self.badtoml(), "nospec.toml"]))
        argv.append("--quiet")
        return [Step(argv)]

    def _misc(self) -> list[Step]:
        return [Step(self.pick([[], ["--version"], ["bogus"], ["edmd", "--help"], ["observables"],
                                ["--ph"], ["edmd", "--phi"], ["table"], ["run"], ["plan"],
                                ["theory"], ["theory", "eta", "--json", "-"],
                                ["observables", "--json"]]))]


SUBPROCESS_SHARE = 0.004
#: signal cases run as subprocesses more often, so that every signal class meets a real process
SIGNAL_SUBPROCESS_SHARE = 0.03


# ------------------------------------------------------------------------------------ fixtures
def _quiet_main(argv: list[str], log: io.StringIO) -> int:
    from hybridshear.cli import main
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            return main(argv)
        except SystemExit as exc:
            return int(exc.code or 0)


def build_fixtures(fx: Path, warm_only: bool = False, light: bool = False) -> None:
    """Real inputs every case copies from: checkpoints, an H5MD and its result, a DSMC result, a
    small sweep store, a LAMMPS deck, a scene TOML.  Built in this process: it also warms the
    compiled kernels that every forked case then inherits."""
    fx.mkdir(parents=True, exist_ok=True)
    log = io.StringIO()
    old = os.getcwd()
    os.chdir(fx)
    try:
        runs = [
            ["edmd", "--phi", "0.5", "--e-n", "0.9", "--n-particles", "32", "--equilibrate", "2",
             "--produce", "40", "--n-blocks", "4", "--checkpoint", "ck_h5.ck",
             "--checkpoint-every", "5", "--h5md", "A.h5md", "--frame-every", "0.02",
             "--json", "A.json", "--quiet"],
            ["edmd", "--phi", "0.3", "--e-n", "0.8", "--e-t", "0.5", "--n-particles", "32",
             "--equilibrate", "1", "--produce", "10", "--n-blocks", "4", "--checkpoint",
             "ck_plain.ck", "--json", "B.json", "--quiet"],
            ["edmd", "--phi", "0.4", "--e-n", "0.7", "--n-particles", "32", "--equilibrate", "0",
             "--produce", "3", "--n-blocks", "2", "--h5md", "other.h5md", "--frame-every", "1",
             "--quiet"],
            ["edmd", "--phi", "0.3", "--e-n", "0.9", "--shear-rate", "0", "--n-particles", "32",
             "--equilibrate", "0", "--produce", "4", "--n-blocks", "2", "--quiet"],
            ["dsmc", "--phi", "0.1", "--e-n", "0.9", "--n-particles", "200", "--equilibrate", "1",
             "--produce", "5", "--n-blocks", "4", "--json", "dsmc.json", "--quiet"],
            ["dsmc", "--phi", "0.1", "--e-n", "0.9", "--n-particles", "200", "--drive", "none",
             "--equilibrate", "1", "--produce", "5", "--n-blocks", "4", "--quiet"],
            ["dsmc", "--phi", "0.1", "--e-n", "0.9", "--n-particles", "200", "--shear-rate", "0",
             "--drive", "none", "--produce", "5", "--quiet"],
            ["analyze", "A.h5md", "--quiet", "--json", "analysis.json"],
            ["lammps", "--n-particles", "32", "--write-deck", "deck", "--quiet"],
            ["sweep", "--store", "store", "--phi", "0.3,0.4", "--e-n", "0.9", "--n-particles",
             "32", "--equilibrate", "2", "--produce", "10", "--n-blocks", "4", "--workers", "1",
             "--quiet"],
        ]
        for argv in runs:
            if warm_only and argv[0] in ("sweep", "lammps") or light and argv[0] == "sweep":
                continue
            t = time.time()
            rc = _quiet_main(argv, log)
            print(f"fixture {' '.join(argv[:2])} …: rc {rc}, {time.time() - t:.1f} s", flush=True)
        if light:  # a store of two documents without a Dask sweep (seconds instead of ~30)
            from hybridshear.sweep.store import Store, scene_hash
            for name in ("A.json", "B.json"):
                doc = json.loads(Path(name).read_text())
                Store("store").write(scene_hash(doc["scene"]), doc)
        Path("scene.toml").write_text('phi = 0.4\ne_n = 0.8\nn_particles = 32\nequilibrate = 0\n'
                                      'produce = 2\nn_blocks = 2\n')
        shutil.copy(REPO / "hybridshear" / "data" / "plan_model.json", "plan_model.json")
        shutil.copy(REPO / "tests" / "data" / "plan_speed_accuracy.csv", ".")
    finally:
        os.chdir(old)
    (fx / "fixtures.log").write_text(log.getvalue())
    need = ["A.h5md", "A.json", "ck_h5.ck", "ck_plain.ck", "other.h5md", "dsmc.json", "deck",
            "store"]
    missing = [n for n in need if not (fx / n).exists() and not warm_only]
    if missing:
        raise SystemExit(f"fuzz: fixtures not built: {missing}; see {fx / 'fixtures.log'}")


def do_setup(case_dir: Path, fx: Path, actions: list[list[str]]) -> None:
    """Run the setup actions of a case in its folder."""
    for a in actions:
        op, args = a[0], a[1:]
        p = case_dir / args[0] if args else None
        if op == "copy":
            src, dst = fx / args[0], case_dir / args[1]
            if dst.exists() or dst.is_symlink():
                continue
            if src.is_dir():
                shutil.copytree(src, dst)
            else:
                shutil.copy(src, dst)
        elif op == "write":
            if not p.exists():
                p.write_text(args[1])
        elif op == "mkdir":
            p.mkdir(parents=True, exist_ok=True)
        elif op == "chmod":
            os.chmod(p, int(args[1], 8))
        elif op == "symlink":
            dst = case_dir / args[1]
            if not dst.is_symlink() and not dst.exists():
                os.symlink(args[0], dst)
        elif op == "mknod":
            if not p.exists():
                try:
                    os.mknod(p, 0o666 | stat.S_IFCHR, os.makedev(int(args[1]), int(args[2])))
                except PermissionError:  # no CAP_MKNOD: a FIFO is a special file too
                    os.mkfifo(p)
        elif op == "truncate":
            data = (fx / args[0]).read_bytes()
            (case_dir / args[1]).write_bytes(data[:int(len(data) * float(args[2]))])
        elif op == "flip":
            data = bytearray((fx / args[0]).read_bytes())
            rr = random.Random(int(args[2]))
            for _ in range(8):
                k = rr.randrange(len(data))
                data[k] ^= 1 << rr.randrange(8)
            (case_dir / args[1]).write_bytes(bytes(data))
        elif op == "storedoc":
            docs = sorted((case_dir / args[0]).glob("*.json"))
            how = args[1]
            if not docs:
                continue
            d = docs[0]
            if how == "swap" and len(docs) > 1:
                shutil.copy(docs[1], d)
            else:
                d.write_text({"null": "null", "number": "42", "empty": "",
                              "garbage": "\x00{]garbage",
                              "foreign_json": json.dumps({"schema": "x/1"}),
                              "truncate": d.read_text()[:100]}.get(how, "null"))
        else:
            raise ValueError(f"unknown setup action {op}")


# --------------------------------------------------------------------------------- the harness
def _child(argv: list[str], case_dir: Path, umask: int, user: str, out: Path, err: Path) -> None:
    """In the forked child: become a fresh ``hybridshear`` process and run ``cli.main``."""
    try:
        os.setpgid(0, 0)
        os.chdir(case_dir)
        os.umask(umask)
        fi = os.open(os.devnull, os.O_RDONLY)
        fo = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        fe = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        os.dup2(fi, 0)
        os.dup2(fo, 1)
        os.dup2(fe, 2)
        for f in (fi, fo, fe):
            os.close(f)
        if user == "nobody":
            pw = pwd.getpwnam("nobody")
            os.setgroups([])
            os.setgid(pw.pw_gid)
            os.setuid(pw.pw_uid)
        # the signal dispositions of a fresh interpreter
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)
        sys.argv = ["hybridshear"] + argv
        from hybridshear.cli import main
        entered = False
        try:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
            for _ in range(200):  # a pending signal's handler runs here, at a loop check
                pass
            entered = True  # a signal before this line came before the command started
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if not isinstance(exc.code, int) and exc.code is not None:
                print(exc.code, file=sys.stderr)
        except KeyboardInterrupt:  # as the interpreter: a traceback and death by SIGINT
            if entered:
                traceback.print_exc()
            sys.stderr.flush()
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGINT)
            rc = 130
        except BaseException:
            traceback.print_exc()
            rc = 1
        try:
            sys.stdout.flush()
        except BaseException:
            traceback.print_exc()
            rc = 120
        with contextlib.suppress(BaseException):
            sys.stderr.flush()
        os._exit(int(rc or 0) & 0xFF)
    except BaseException:
        with contextlib.suppress(BaseException):
            traceback.print_exc()
            sys.stderr.flush()
        os._exit(99)


def _preexec(umask: int, user: str):
    def f():
        os.setpgid(0, 0)
        os.umask(umask)
        # the dispositions of a process started from an interactive shell: a harness run in the
        # background (``cmd &``) ignores SIGINT, exec keeps an ignored signal ignored, and
        # Python then leaves SIGINT ignored -- a subprocess case's Ctrl-C was lost (seed 2026,
        # case 2884: killed at 60 s with no output)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if user == "nobody":
            pw = pwd.getpwnam("nobody")
            os.setgroups([])
            os.setgid(pw.pw_gid)
            os.setuid(pw.pw_uid)
    return f


def _kill_group(pgid: int) -> int:
    """SIGKILL what is left of a case's process group; the number of processes it held."""
    try:
        os.killpg(pgid, 0)
    except (ProcessLookupError, PermissionError):
        return 0  # the group is gone (the usual case): no /proc walk
    n = 0
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        with contextlib.suppress(OSError, ValueError, IndexError):
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                n += 1
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)
    return n


def invoke(step: Step, case: Case, case_dir: Path, k: int, wall_limit: float) -> dict[str, Any]:
    """Run one step (forked or as a subprocess), signal it if asked; what happened."""
    out, err = case_dir / f"step{k}.out", case_dir / f"step{k}.err"
    t0 = time.monotonic()
    if case.mode == "subprocess":
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        with open(out, "wb") as fo, open(err, "wb") as fe:
            proc = subprocess.Popen([sys.executable, "-m", "hybridshear", *step.argv],
                                    cwd=case_dir, stdin=subprocess.DEVNULL, stdout=fo, stderr=fe,
                                    preexec_fn=_preexec(case.umask, case.user), env=env)
        pid = proc.pid
    else:
        for f in (out, err):  # (a child killed at once has not opened them)
            f.touch()
        sys.stdout.flush()
        sys.stderr.flush()
        # signals wait until the child is a ``hybridshear`` process (not in at-fork hooks)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        pid = os.fork()
        if pid == 0:
            _child(step.argv, case_dir, case.umask, case.user, out, err)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    sent = None
    timed_out = False
    status = None
    while True:
        wpid, st = os.waitpid(pid, os.WNOHANG)
        if wpid:
            status = st
            break
        now = time.monotonic() - t0
        if step.signal and sent is None and now >= step.delay:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, SIGNALS[step.signal])
            sent = round(now, 3)
        if now > wall_limit:
            timed_out = True
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.01 if now < 2 else 0.05)
    wall = time.monotonic() - t0
    if case.mode == "subprocess":
        proc.returncode = 0  # reaped above
    left = _kill_group(pid)
    if os.WIFEXITED(status):
        rc = os.WEXITSTATUS(status)
    else:
        rc = -os.WTERMSIG(status)
    return {"argv": step.argv, "rc": rc, "wall": round(wall, 3), "signal": step.signal,
            "sent_at": sent, "timed_out": timed_out, "left_in_group": left,
            "stdout": out.name, "stderr": err.name}


def snapshot(case_dir: Path) -> dict[str, tuple]:
    """(kind, mode, mtime_ns, size) of every entry under the case folder (symlinks not followed)."""
    out = {}
    for root, dirs, files in os.walk(case_dir):
        for n in dirs + files:
            p = Path(root) / n
            with contextlib.suppress(OSError):
                st = os.lstat(p)
                out[str(p.relative_to(case_dir))] = (stat.S_IFMT(st.st_mode),
                                                     stat.S_IMODE(st.st_mode), st.st_mtime_ns,
                                                     st.st_size)
    return out


def _specials_ok() -> list[str]:
    bad = []
    for p in ("/dev/null", "/dev/full"):
        with contextlib.suppress(OSError):
            if not stat.S_ISCHR(os.stat(p).st_mode):
                bad.append(p)
    return bad


def judge_doc(path: Path) -> tuple[str | None, str | None]:
    """(status, why-rejected) of a result document; rejected = ``ok`` but a check would fail."""
    from hybridshear import methods
    from hybridshear.checks import judge
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None, None
    if not isinstance(doc, dict) or not str(doc.get("schema", "")).startswith("hybridshear.result"):
        return None, None
    st = doc.get("status")
    if st != "ok":
        return st, None
    own = [c.get("name") for c in doc.get("checks") or [] if isinstance(c, dict)
           and c.get("passed") is False]
    if own:
        return st, f"status ok with failing checks of its own: {own}"
    name = doc.get("method")
    try:
        groups = methods.get(name).checks if name in methods.names() else None
        checks, verdict = judge(doc, groups=groups)
    except Exception as exc:  # noqa: BLE001 -- a document the checks cannot read is a finding
        return st, f"checks raise {type(exc).__name__}: {exc}"
    if verdict != "ok":
        bad = [c["name"] for c in checks if c.get("passed") is False]
        return st, f"checks reject it: {bad}"
    return st, None


def run_case(case: Case, base: Path, fx: Path, wall_limit: float) -> dict[str, Any]:
    case_dir = base / "cases" / f"{case.id:05d}"
    if case_dir.exists():
        for root, dirs, _ in os.walk(case_dir):
            for d in dirs:
                with contextlib.suppress(OSError):
                    os.chmod(Path(root) / d, 0o755)
        shutil.rmtree(case_dir)
    case_dir.mkdir(parents=True)
    do_setup(case_dir, fx, case.setup)
    if case.user == "nobody":
        os.chmod(case_dir, 0o777)
        for root, dirs, files in os.walk(case_dir):
            for n in dirs + files:
                p = Path(root) / n
                if p.is_symlink():
                    continue
                st = os.lstat(p)
                if stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode):
                    if not (Path(root) == case_dir / "ro" or p == case_dir / "ro"
                            or stat.S_IMODE(st.st_mode) == 0o555):
                        os.chmod(p, 0o777 if stat.S_ISDIR(st.st_mode) else 0o666)
    before = snapshot(case_dir)
    res: dict[str, Any] = {"id": case.id, "command": case.command, "kind": case.kind,
                           "mode": case.mode, "umask": oct(case.umask), "user": case.user,
                           "tags": case.tags, "steps": [], "failures": []}
    killed = False
    for k, step in enumerate(case.steps):
        pre = snapshot(case_dir)
        r = invoke(step, case, case_dir, k, wall_limit)
        res["steps"].append(r)
        errtext = (case_dir / r["stderr"]).read_text(errors="replace")
        r["stderr_tail"] = errtext[-600:]
        if TRACEBACK in errtext:
            res["failures"].append(f"step {k}: traceback")
        if r["timed_out"]:
            res["failures"].append(f"step {k}: over {wall_limit:g} s")
        if r["rc"] < 0 and not (step.signal and r["sent_at"] is not None):
            res["failures"].append(f"step {k}: died by signal {-r['rc']} not sent")
        if r["rc"] < 0 and -r["rc"] != SIGNALS.get(step.signal or "", 0) and not r["timed_out"]:
            res["failures"].append(f"step {k}: died by signal {-r['rc']}")
        if step.signal == "KILL" and r["sent_at"] is not None and r["rc"] == -9:
            killed = True
        if r["left_in_group"] and not (step.signal == "KILL" and r["rc"] == -9):
            res["failures"].append(f"step {k}: {r['left_in_group']} processes left running")
        r["outcome"] = outcome(r, case_dir)
        if r["outcome"] == "refused":
            # a refusal comes before any output is created or touched
            post = snapshot(case_dir)
            touched = sorted(p for p, v in post.items()
                             if not re.fullmatch(r"step\d+\.(out|err)", p)
                             and (p not in pre or (v[0] != stat.S_IFDIR and pre[p][2:] != v[2:])))
            touched += sorted(p for p in pre if p not in post)
            if touched:
                res["failures"].append(f"step {k}: refused but wrote {touched[:5]}")
    after = snapshot(case_dir)
    res["failures"] += file_checks(case, case_dir, before, after, killed)
    bad = _specials_ok()
    if bad:
        res["failures"].append(f"special files replaced: {bad}")
    return res


def outcome(r: dict[str, Any], case_dir: Path) -> str:
    rc = r["rc"]
    if r["timed_out"]:
        return "timeout"
    if rc == 0:
        err = (case_dir / r["stderr"]).read_text(errors="replace")
        return "warning" if ": warning:" in err else "ok"
    if rc == 2:
        return "refused"
    if rc in (130, 143, -2, -15, -9) and r["sent_at"] is not None:
        return "interrupted" if rc > 0 else "killed"
    return f"other(rc={rc})"


def file_checks(case: Case, case_dir: Path, before: dict, after: dict, killed: bool) -> list[str]:
    fails = []
    new = {p: v for p, v in after.items() if p not in before}
    changed = {p: v for p, v in after.items() if p in before and v[2] != before[p][2]}
    for p, (kind, mode, _, _) in new.items():
        if p.startswith("step") and p.endswith((".out", ".err")):
            continue
        name = Path(p).name
        if TMP_RE.search(name) and not killed:
            fails.append(f"stray temporary {p}")
        if kind == stat.S_IFREG and not killed:
            want = {0o666 & ~case.umask, 0o777 & ~case.umask}
            if mode not in want:
                fails.append(f"{p}: mode {oct(mode)} with umask {oct(case.umask)}")
    for p, v in before.items():
        if v[0] != stat.S_IFREG and v[0] != stat.S_IFDIR and v[0] != stat.S_IFLNK:
            now = after.get(p)
            if now is None or now[0] != v[0]:
                fails.append(f"special file {p} replaced or removed")
        if v[0] == stat.S_IFLNK and (after.get(p) or (None,))[0] != stat.S_IFLNK:
            fails.append(f"symlink {p} replaced by a regular file")
    # every result document written (new or rewritten) with status ok: would a check reject it?
    for p in list(new) + list(changed):
        if not p.endswith(".json") and "json" not in p and Path(p).suffix not in ("", ".out"):
            continue
        if p.startswith("step") and p.endswith(".err"):
            continue
        full = case_dir / p
        if not full.is_file():
            continue
        st, why = judge_doc(full)
        if why:
            fails.append(f"ok document {p} rejected: {why}")
    return fails


def repro(case: Case, seed: int, cases: int) -> str:
    line = " ; ".join("hybridshear " + " ".join(shlex.quote(a) for a in s.argv)
                      + (f"  # then kill -{s.signal} after {s.delay} s" if s.signal else "")
                      for s in case.steps)
    return (f"python tools/fuzz.py --seed {seed} --cases {cases} --only {case.id} --out /tmp/fz"
            f"   # {line}   (setup: {case.setup})")


def summarise(results: list[dict[str, Any]], cases: list[Case], seed: int, n: int,
              wall: float) -> dict[str, Any]:
    steps = [s for r in results for s in r["steps"]]
    rep: dict[str, Any] = {
        "seed": seed, "cases": len(results), "invocations": len(steps),
        "wall_s": round(wall, 1),
        "by_command": dict(Counter(r["command"] for r in results)),
        "by_kind": dict(Counter(r["kind"] for r in results)),
        "by_mode": dict(Counter(r["mode"] for r in results)),
        "by_user": dict(Counter(r["user"] for r in results)),
        "by_signal": dict(Counter(s["signal"] or "none" for s in steps)),
        "signals_delivered": dict(Counter(s["signal"] for s in steps if s["sent_at"] is not None)),
        "resumed_after_signal": sum(1 for r in results if len(r["steps"]) > 1),
        "by_outcome": dict(Counter(s["outcome"] for s in steps)),
        "by_outcome_mode": dict(Counter(f"{r['mode']}:{s['outcome']}" for r in results
                                        for s in r["steps"])),
        "tracebacks": sum(1 for r in results for f in r["failures"] if "traceback" in f),
        "over_wall_limit": sum(1 for s in steps if s["timed_out"]),
        "ok_docs_rejected": sum(1 for r in results for f in r["failures"] if "rejected" in f),
        "file_failures": sum(1 for r in results for f in r["failures"]
                             if any(w in f for w in ("stray", "mode", "replaced", "refused but wrote"))),
        "other_failures": sum(1 for r in results for f in r["failures"]
                              if not any(w in f for w in ("traceback", "over", "rejected",
                                                          "stray", "mode", "replaced",
                                                          "refused but wrote"))),
        "max_wall_s": max((s["wall"] for s in steps), default=0),
        # how long an interrupted command took to end after SIGINT/SIGTERM (fork mode: the
        # command was running; subprocess mode may include the interpreter's start-up)
        "interrupt_latency_s": _latency([s for r in results if r["mode"] == "fork"
                                         for s in r["steps"]]),
        "failed_cases": sum(1 for r in results if r["failures"]),
    }
    by_id = {c.id: c for c in cases}
    rep["failures"] = [{"id": r["id"], "failures": r["failures"],
                        "stderr_tail": [s["stderr_tail"][-300:] for s in r["steps"]],
                        "repro": repro(by_id[r["id"]], seed, n)}
                       for r in results if r["failures"]]
    return rep


def _latency(steps: list[dict[str, Any]]) -> dict[str, float] | None:
    lat = sorted(s["wall"] - s["sent_at"] for s in steps
                 if s["signal"] in ("INT", "TERM") and s["sent_at"] is not None
                 and s["outcome"] == "interrupted")
    if not lat:
        return None
    return {"n": len(lat), "median": round(lat[len(lat) // 2], 3), "max": round(lat[-1], 3)}


def warm_check() -> None:
    """The package must import cleanly in the parent (the children inherit it), with the modules
    the commands import lazily (scipy.stats for the checks' t quantiles, MDAnalysis, h5py):
    under load a child importing scipy.stats alone took tens of seconds."""
    import hybridshear.cli  # noqa: F401
    from hybridshear.cli import build_parser
    build_parser()
    import h5py  # noqa: F401
    import MDAnalysis  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.stats  # noqa: F401
    from hybridshear import checks, methods  # noqa: F401
    with contextlib.suppress(ImportError):  # an unprivileged child cannot read /root's packages
        import distributed  # noqa: F401


def main(argv: list[str] | None = None) -> int:
    global SUBPROCESS_SHARE
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--out", type=Path, required=True, help="report folder (cases/ inside)")
    ap.add_argument("--only", type=str, help="comma-separated case ids to run (of the same seed)")
    ap.add_argument("--kinds", type=str, help="comma-separated case kinds to keep")
    ap.add_argument("--wall-limit", type=float, default=60.0)
    ap.add_argument("--subprocess-share", type=float, default=0.004,
                    help="share of cases run as python -m hybridshear (0.03 of signal cases)")
    ap.add_argument("--fixtures", type=Path, help="reuse this fixture folder")
    ap.add_argument("--keep", action="store_true", help="keep the folders of passing cases")
    ap.add_argument("--light", action="store_true",
                    help="fixtures without the Dask sweep (the store is written directly)")
    ap.add_argument("--summarise", action="store_true",
                    help="only rebuild OUT/report.json from OUT/cases.jsonl")
    a = ap.parse_args(argv)
    SUBPROCESS_SHARE = a.subprocess_share
    if a.summarise:
        results = [json.loads(x) for x in (a.out / "cases.jsonl").read_text().splitlines()]
        gen = Gen(a.seed)
        rep = summarise(results, [gen.make(r["id"]) for r in results], a.seed, a.cases, 0.0)
        (a.out / "report.json").write_text(json.dumps(rep, indent=1))
        print(json.dumps({k: v for k, v in rep.items() if k != "failures"}, indent=1))
        return 1 if rep["failed_cases"] else 0
    a.out = a.out.resolve()
    a.out.mkdir(parents=True, exist_ok=True)
    warm_check()
    t0 = time.monotonic()
    fx = (a.fixtures or a.out / "fixtures").resolve()
    if not (fx / "store").exists():
        build_fixtures(fx, light=a.light)
    else:  # reusing: still warm the kernels here
        build_fixtures(a.out / "warm", warm_only=True)
    for root, dirs, files in os.walk(fx):  # readable by the unprivileged cases
        for n in dirs + files:
            with contextlib.suppress(OSError):
                os.chmod(Path(root) / n, 0o755 if n in dirs else 0o644)
    os.chmod(fx, 0o755)
    gen = Gen(a.seed)
    cases = [gen.make(i) for i in range(a.cases)]
    if a.only:
        keep = {int(x) for x in a.only.split(",")}
        cases = [c for c in cases if c.id in keep]
    if a.kinds:
        ks = set(a.kinds.split(","))
        cases = [c for c in cases if c.kind in ks]
    results = []
    with open(a.out / "cases.jsonl", "w") as log:
        for j, case in enumerate(cases):
            try:
                r = run_case(case, a.out, fx, a.wall_limit)
            except Exception as exc:  # noqa: BLE001 -- the harness's own failure, not the case's
                r = {"id": case.id, "command": case.command, "kind": case.kind,
                     "mode": case.mode, "user": case.user, "tags": case.tags, "steps": [],
                     "failures": [f"harness error {type(exc).__name__}: {exc}"]}
            results.append(r)
            log.write(json.dumps(r) + "\n")
            log.flush()
            if not r["failures"] and not a.keep:
                d = a.out / "cases" / f"{case.id:05d}"
                for root, dirs, _ in os.walk(d):
                    for dd in dirs:
                        with contextlib.suppress(OSError):
                            os.chmod(Path(root) / dd, 0o755)
                shutil.rmtree(d, ignore_errors=True)
            if r["failures"]:
                print(f"case {case.id} FAIL {r['failures']}  {repro(case, a.seed, a.cases)}",
                      flush=True)
            if (j + 1) % 50 == 0:
                print(f"{j + 1}/{len(cases)} cases, {time.monotonic() - t0:.0f} s", flush=True)
    rep = summarise(results, cases, a.seed, a.cases, time.monotonic() - t0)
    (a.out / "report.json").write_text(json.dumps(rep, indent=1))
    short = {k: v for k, v in rep.items() if k != "failures"}
    print(json.dumps(short, indent=1))
    return 1 if rep["failed_cases"] else 0


if __name__ == "__main__":
    sys.exit(main())

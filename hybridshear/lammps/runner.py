"""Run ``lammps_inputs/usf_granular.lmp`` for a :class:`LammpsScene` and build its result document.

The input script does all the sampling (every-step stress averages, contact counts, closest
approaches) and writes plain-text block files; this module only sets its ``${variables}``, writes
them as a deck (:mod:`hybridshear.lammps.deck`) into the working folder, runs the deck's own command
line there (the wheel's ``lmp`` as a child process, under the mpich wheel's ``mpiexec`` with
``--mpi``), follows its log for the progress bar and turns the block files into observables with
block-average standard errors.  Any failure of the run becomes a result document with status
``failed`` and its reason.
"""
from __future__ import annotations

import contextlib
import math
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridshear.errors import LammpsRunError, Terminated, sigterm_raises  # noqa: F401
from hybridshear.checks import finish
from hybridshear.io.result import cpu_seconds, make_result
from hybridshear.progress import disable_flag
from hybridshear.lammps import _loader, deck
from hybridshear.lammps.contact import INERTIA_SPHERE
from hybridshear.lammps.scene import LammpsScene
from hybridshear.stats import equal_blocks, mean_and_error

#: fewer steps per contact than this cannot resolve the contact: the run is refused as failed
MIN_STEPS_PER_CONTACT = 10.0
#: a closest approach deeper than this (in d) means the spheres are too soft for the flow
MAX_OVERLAP = 0.25
#: LAMMPS' velocity seed must be a positive 31-bit integer
_SEED_MOD = 2 ** 31 - 2


#: seconds LAMMPS gets to exit after SIGTERM before it is killed
CHILD_GRACE_S = 5.0


def _stop_child(proc: subprocess.Popen) -> None:
    """End ``proc`` and everything it started (its own process group): SIGTERM, then SIGKILL."""
    for sig, wait in ((signal.SIGTERM, CHILD_GRACE_S), (signal.SIGKILL, CHILD_GRACE_S)):
        if proc.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(wait)
    # ranks of mpiexec may outlive it by a moment: the group gets a last SIGKILL
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)


@dataclass
class RunFiles:
    """Paths of one run's outputs (prefix ``<workdir>/usf``)."""

    workdir: Path

    @property
    def prefix(self) -> Path:
        return self.workdir / "usf"

    def __getattr__(self, ext: str) -> Path:  # .ave, .samples, .histo, .log, .restart
        if ext.startswith("_"):
            raise AttributeError(ext)
        return self.workdir / f"usf.{ext}"


def block_mean_se(x: np.ndarray, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of rows ``x`` (time along axis 0) from ``n_blocks`` equal blocks.

    The earliest rows that do not fill a block are dropped.
    """
    x = np.asarray(x, dtype=float)
    m = x.shape[0] // n_blocks
    if m < 1:
        raise LammpsRunError(f"only {x.shape[0]} block averages for n_blocks={n_blocks}: "
                             "lengthen the production run or lower n_blocks")
    return mean_and_error(equal_blocks(x, n_blocks))


def _tensor(v6: np.ndarray) -> list[list[float]]:
    """LAMMPS (xx, yy, zz, xy, xz, yz) → symmetric 3×3 list."""
    xx, yy, zz, xy, xz, yz = (float(a) for a in v6)
    return [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]


def _read_columns(path: Path) -> np.ndarray:
    import warnings
    try:
        with warnings.catch_warnings():  # an empty file is reported below, not as a warning
            warnings.filterwarnings("ignore", message=".*input contained no data")
            a = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise LammpsRunError(f"cannot read {path.name} ({exc})") from None
    if a.size == 0:
        raise LammpsRunError(f"{path.name} is empty: the production run wrote no block")
    return a


def _read_histo_minima(path: Path) -> np.ndarray:
    """Per-block minimum pair distance from the ``fix ave/histo`` file (NaN when no contacts)."""
    out = []
    for line in path.read_text().splitlines():
        t = line.split()
        if line.startswith("#") or len(t) != 6:
            continue
        total, vmin = float(t[2]), float(t[4])
        out.append(vmin if total > 0 else np.nan)
    return np.array(out)


def dashpot_coefficient(e_n: float, stiffness: float, m_eff: float = 0.5) -> float:
    """η_n of LAMMPS' Hooke contact with ``damping coeff_restitution``: 2 ζ √(m_eff k_n) with
    ζ = −ln e / √(π² + ln² e) (the contact of the input script; 0 for e_n = 1)."""
    le = -math.log(e_n)
    return 2.0 * le / math.sqrt(math.pi ** 2 + le ** 2) * math.sqrt(m_eff * stiffness)


def _read_pair_dissipation(path: Path, stiffness: float, eta: float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Steps and the dashpot power Σ_contacts (F − k_n (1 − r))²/η_n of each ``dump local``
    snapshot of (r, F) pairs (``usf.pairs``; each step once).

    F = k_n δ + η_n v_n for a Hooke contact with a linear dashpot, so F − k_n δ = η_n v_n and the
    power η_n v_n² is its square over η_n.
    """
    steps: list[int] = []
    power: list[float] = []
    with open(path) as fh:
        lines = iter(fh)
        for line in lines:
            if not line.startswith("ITEM: TIMESTEP"):
                continue
            step = int(next(lines))
            next(lines)                      # ITEM: NUMBER OF ENTRIES
            n = int(next(lines))
            for _ in range(4):               # ITEM: BOX BOUNDS and its three lines
                next(lines)
            next(lines)                      # ITEM: ENTRIES ...
            rf = np.array([next(lines).split() for _ in range(n)], dtype=float).reshape(n, 2)
            fd = rf[:, 1] - stiffness * (1.0 - rf[:, 0])
            if steps and steps[-1] == step:   # a snapshot written again at a run's start
                continue
            steps.append(step)
            power.append(float(np.sum(fd * fd)) / eta if eta > 0 else 0.0)
    return np.asarray(steps, dtype=np.int64), np.asarray(power)


def _rows_of(steps: np.ndarray, row_steps: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean of the samples (``steps``, ``values``) inside each block row: row i averages the
    samples with row_steps[i − 1] < step ≤ row_steps[i] (row 0: the block before row_steps[0])."""
    width = row_steps[1] - row_steps[0] if row_steps.size > 1 else row_steps[0]
    edges = np.concatenate([[row_steps[0] - width], row_steps])
    idx = np.searchsorted(edges, steps, side="left") - 1
    ok = (idx >= 0) & (idx < row_steps.size)
    sums = np.bincount(idx[ok], weights=values[ok], minlength=row_steps.size)
    counts = np.bincount(idx[ok], minlength=row_steps.size)
    if np.any(counts == 0):
        raise LammpsRunError("usf.pairs has no dissipation sample in some block: the pair dump "
                             "and the block averages do not match")
    return sums / counts


def _log_info(log: Path) -> dict[str, Any]:
    """The ``HYBRIDSHEAR`` line, the loop times and the first ERROR line of a LAMMPS log."""
    info: dict[str, Any] = {"loops": {"equilibrate": [], "produce": []}}
    if not log.exists():
        return info
    phase = "equilibrate"
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("HYBRIDSHEAR tc"):
            t = line.split()[1:]
            info.update({t[i]: float(t[i + 1]) for i in range(0, len(t) - 1, 2)})
        elif line.startswith("HYBRIDSHEAR phase"):
            phase = line.split()[2]
        elif line.startswith("Loop time of"):
            m = re.match(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", line)
            if m:
                info["loops"].setdefault(phase, []).append(
                    (float(m.group(1)), int(m.group(2)), int(m.group(3))))
        elif line.startswith("ERROR") and "error" not in info:
            info["error"] = line.strip()
    return info


class _LogFollower(threading.Thread):
    """Follow a LAMMPS log and move a tqdm bar with the thermo step numbers."""

    def __init__(self, log: Path, progress: bool, desc: str):
        super().__init__(daemon=True)
        self.log, self.progress, self.desc = log, progress, desc
        self.stop = threading.Event()
        self.saw_nan = False

    def run(self) -> None:
        from tqdm import tqdm
        bar = None
        pos = 0
        buf = ""
        in_thermo = False
        while True:
            done = self.stop.is_set()
            if self.log.exists():
                with open(self.log, errors="replace") as fh:
                    fh.seek(pos)
                    buf += fh.read()
                    pos = fh.tell()
                *lines, buf = buf.split("\n")
                for line in lines:
                    if line.startswith("HYBRIDSHEAR tc") and bar is None:
                        t = line.split()
                        total = int(float(t[t.index("eq_steps") + 1]) +
                                    float(t[t.index("prod_steps") + 1]))
                        bar = tqdm(total=total, desc=self.desc, unit="step", file=sys.stderr,
                                   disable=disable_flag(self.progress), smoothing=0.1)
                    tok = line.split()
                    if tok[:1] == ["Step"]:
                        in_thermo = True
                        continue
                    if line.startswith("Loop time"):
                        in_thermo = False
                    if bar is not None and in_thermo and tok and tok[0].isdigit():
                        if any(x.lower() in ("nan", "-nan", "inf", "-inf") for x in tok):
                            self.saw_nan = True
                        bar.n = min(int(tok[0]), bar.total)
                        bar.refresh()
            if done:
                break
            time.sleep(0.2)
        if bar is not None:
            bar.close()


class LammpsRun:
    """One LAMMPS soft-sphere run of a :class:`LammpsScene`.

    Parameters
    ----------
    scene : LammpsScene
    mpi : int, optional
        Number of MPI ranks (``mpiexec`` of the mpich wheel); None = serial, in this process.
    workdir : path, optional
        Where LAMMPS writes its files (kept); default a temporary directory (removed).
    dump : path, optional
        Write a ``dump custom`` trajectory of the production run here.
    dump_strain : float
        Strain between dump frames.
    block_strain : float, optional
        Strain per block average written by LAMMPS (regrouped into ``scene.n_blocks`` blocks);
        default min(0.05, produce_strain/(10 n_blocks)).
    sample_every : int
        Steps between contact-count samples (≪ t_c/dt; contact starts are missed at a rate
        ~ collision rate × sample interval).
    overlap_every : int
        Steps between closest-approach samples.
    progress : bool or None
        A bar on stderr: True always, None (default) only when stderr is a terminal, False never.
    """

    def __init__(self, scene: LammpsScene, *, mpi: int | None = None,
                 workdir: str | Path | None = None, dump: str | Path | None = None,
                 dump_strain: float = 0.1, block_strain: float | None = None, sample_every: int = 1,
                 overlap_every: int = 10,
                 progress: bool | None = None, restart_in: str | Path | None = None):
        self.scene = scene
        self.mpi = mpi
        self.workdir = Path(workdir) if workdir is not None else None
        self.dump = Path(dump).resolve() if dump is not None else None
        self.dump_strain = dump_strain
        # ~10 written blocks per standard-error block, at most 0.05 strain each
        self.block_strain = (block_strain if block_strain is not None
                             else min(0.05, scene.produce_strain / (10 * scene.n_blocks)))
        self.sample_every = int(sample_every)
        self.overlap_every = int(overlap_every)
        self.progress = progress
        self.restart_in = Path(restart_in).resolve() if restart_in is not None else None

    # ----------------------------------------------------------------- input variables
    def variables(self, files: RunFiles | None = None) -> dict[str, str]:
        """The ``-var`` settings of usf_granular.lmp for this run.

        Every path is relative to the working (deck) folder the script runs in: outputs
        ``usf.*``, the dump ``usf.dump``, the restart to continue from ``start.restart``
        (``files`` is accepted for compatibility and not used).
        """
        s = self.scene
        dt = s.time_step
        nblock_steps = max(1, int(round(self.block_strain / (s.shear_rate * dt))))
        v = {
            "phi": repr(s.phi), "cells": str(s.cells), "en": repr(s.e_n), "kn": repr(s.stiffness),
            "kt_ratio": repr(s.kt_ratio), "mu": repr(s.friction if s.rough else 0.0),
            "erate": repr(s.shear_rate), "dt": repr(dt), "eq_strain": repr(s.equilibrate_strain),
            "prod_strain": repr(s.produce_strain), "block_strain": repr(self.block_strain),
            "sample_every": str(self.sample_every), "overlap_every": str(self.overlap_every),
            "seed": str(s.seed % _SEED_MOD + 1),
            "T0": repr(1.0 * s.shear_rate ** 2),
            "thermo_every": str(max(100, (s.steps(s.equilibrate_strain)
                                          + s.steps(s.produce_strain)) // 400)),
            "out": deck.PREFIX,
            "dump_every": "0", "restart": "1" if self.restart_in else "0",
            # smooth contacts: pair forces for the dashpot's dissipation (rough ones also lose
            # energy by Coulomb sliding, which the normal force does not give)
            "diss_every": "0" if s.rough else str(self.overlap_every),
        }
        lcm = self.sample_every * self.overlap_every
        if nblock_steps < lcm:
            v["block_strain"] = repr(lcm * s.shear_rate * dt)
        if self.restart_in is not None:
            v["restart_in"] = deck.RESTART_IN
        if self.dump is not None:
            v["dump_every"] = str(max(1, int(round(self.dump_strain / (s.shear_rate * dt)))))
            v["dump_file"] = deck.DUMP_FILE
        return v

    def command_line(self, files: RunFiles | None = None, script: Path | None = None) -> list[str]:
        """``lmp`` arguments (without the executable) of this run, relative to its deck folder."""
        args = deck.lmp_arguments(self.variables())
        if script is not None:
            args[1] = str(script)
        return args

    # ----------------------------------------------------------------- running
    def _execute(self, files: RunFiles) -> str | None:
        """Run the deck written in ``files.workdir``; return an error reason or None."""
        # the deck holds a private copy of the script (LAMMPS reads it line by line as it runs)
        args = self.command_line()
        # always a child process: some LAMMPS error paths abort() the process they run in, which
        # in-process would take the caller (a sweep worker, a test session) down with it
        cmd = [str(_loader.lmp_binary())] + args
        if self.mpi:
            cmd = [str(_loader.mpiexec_binary()), "-n", str(int(self.mpi))] + cmd
        # its own process group: a signal to us is handled here, and the whole group (mpiexec
        # and its ranks) is stopped on the way out
        with open(files.workdir / "usf.stdout", "w+") as out:
            proc = None
            try:
                proc = subprocess.Popen(cmd, env=_loader.child_env(), cwd=files.workdir,
                                        stdout=out, stderr=subprocess.STDOUT, text=True,
                                        start_new_session=True)
                proc.wait()
            except BaseException:  # Ctrl-C, SIGTERM (Terminated), anything: no orphan
                if proc is not None:
                    _stop_child(proc)
                raise
            out.seek(0)
            text = out.read()
        made = files.workdir / deck.DUMP_FILE
        if self.dump is not None and made.exists() and made.resolve() != self.dump:
            self.dump.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(made, self.dump)
        if proc.returncode != 0:
            err = _log_info(files.log).get("error")
            tail = (text or "").strip().splitlines()[-1:] or [""]
            how = (f"killed by signal {-proc.returncode}" if proc.returncode < 0
                   else f"exited with code {proc.returncode}")
            return err or f"LAMMPS {how}: {tail[0]}"
        return None

    def run(self) -> dict[str, Any]:
        """Run and return the result document (status ``failed`` with a reason on failure)."""
        started = time.time()
        s = self.scene
        if s.steps_per_contact < MIN_STEPS_PER_CONTACT:
            return self._failed(started, f"time step dt={s.time_step:.4g} too large for stiffness "
                                f"k_n={s.stiffness:.4g}: t_c/dt = {s.steps_per_contact:.3g} < "
                                f"{MIN_STEPS_PER_CONTACT:g} steps per contact (t_c = {s.tc:.4g})")
        own_tmp = self.workdir is None
        with sigterm_raises():
            workdir = (Path(tempfile.mkdtemp(prefix="hybridshear-lammps-")) if own_tmp
                       else self.workdir)
            try:
                return self._run_in(workdir, started)
            finally:  # also on Ctrl-C and SIGTERM: a temporary folder never outlives the run
                if own_tmp:
                    shutil.rmtree(workdir, ignore_errors=True)

    def _run_in(self, workdir: Path, started: float) -> dict[str, Any]:
        s = self.scene
        workdir = workdir.resolve()
        workdir.mkdir(parents=True, exist_ok=True)
        files = RunFiles(workdir)
        try:  # the deck first: it copies a restart file that may be this folder's usf.restart
            deck.write_deck(self, workdir)
        except deck.DeckError as exc:  # (run() removes a temporary folder)
            return self._failed(started, str(exc))
        for p in workdir.glob("usf.*"):
            p.unlink()
        cpu0 = cpu_seconds()
        ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall0 = time.perf_counter()
        follower = _LogFollower(files.log, self.progress,
                                desc=f"lammps k={s.stiffness:.3g} N={s.n_particles}")
        follower.start()
        try:
            error = self._execute(files)
        finally:
            follower.stop.set()
            follower.join()
        wall = time.perf_counter() - wall0
        ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = cpu_seconds() - cpu0 + (ch1.ru_utime - ch0.ru_utime) + (ch1.ru_stime - ch0.ru_stime)
        try:
            if error is not None:
                raise LammpsRunError(error)
            doc = self._analyse(files, started, wall, cpu, follower.saw_nan)
        except LammpsRunError as exc:
            doc = self._failed(started, str(exc), wall=wall, cpu=cpu)
        return doc

    # ----------------------------------------------------------------- analysis
    def _scene_dict(self) -> dict[str, Any]:
        d = self.scene.to_dict()
        d.update(kt_ratio=self.scene.kt_ratio, time_step=self.scene.time_step,
                 block_strain=self.block_strain, sample_every=self.sample_every,
                 overlap_every=self.overlap_every,
                 mpi_ranks=int(self.mpi or 1))
        return d

    def _failed(self, started: float, reason: str, wall: float = 0.0,
                cpu: float = 0.0) -> dict[str, Any]:
        s = self.scene
        return make_result("lammps", self._scene_dict(), {}, {},
                           {"tc": s.tc, "dt": s.time_step, "steps_per_contact": s.steps_per_contact},
                           {"wall_s": wall, "cpu_s": cpu}, status="failed", reason=reason,
                           started=started)

    def _analyse(self, files: RunFiles, started: float, wall: float, cpu: float,
                 saw_nan: bool) -> dict[str, Any]:
        s = self.scene
        info = _log_info(files.log)
        ave = _read_columns(files.ave)
        smp = _read_columns(files.samples)
        if saw_nan or not np.all(np.isfinite(ave)) or not np.all(np.isfinite(smp)):
            raise LammpsRunError("NaN in the LAMMPS output (the integration blew up: time step "
                                 "too large for the stiffness?)")
        n_atoms = int(info.get("natoms", s.n_particles))
        volume = float(info["volume"])
        dt = float(info.get("dt", s.time_step))
        nb = s.n_blocks
        # .ave columns: step, T, E_rot, P[6], Pk[6], Pv[6], <ω>[3]
        m_ave, e_ave = block_mean_se(ave[:, 1:], nb)
        T, eT = m_ave[0], e_ave[0]
        # rotational temperature about the mean spin (as EDMD): 3 T_r = I <|ω − <ω>|²>
        w_mean = m_ave[20:23] if m_ave.shape[0] >= 23 else np.zeros(3)
        T_rot = (2.0 * m_ave[1] / n_atoms - INERTIA_SPHERE * float(w_mean @ w_mean)) / 3.0
        eT_rot = 2.0 * e_ave[1] / (3.0 * n_atoms)
        P, Pk, Pv = m_ave[2:8], m_ave[8:14], m_ave[14:20]
        eP, ePk, ePv = e_ave[2:8], e_ave[8:14], e_ave[14:20]
        # p and −P_xy with errors from their own block series
        p_series = ave[:, 3:6].mean(axis=1)
        mp, ep = block_mean_se(p_series, nb)
        # .samples columns: step, contacts per particle, Σ max(0, Δcn) per sample, ⟨v_x − u_x⟩
        sample_dt = self.sample_every * dt
        m_s, e_s = block_mean_se(smp[:, 1:3], nb)
        z, ez = m_s[0], e_s[0]
        starts_rate = m_s[1] / 2.0 / sample_dt          # contact starts per unit time
        e_starts = e_s[1] / 2.0 / sample_dt
        coll_rate = 2.0 * starts_rate / n_atoms          # each start counts for two particles
        e_coll = 2.0 * e_starts / n_atoms
        nu, e_nu = starts_rate / volume, e_starts / volume
        nu_star = nu / (s.phi ** 2 * math.sqrt(T))
        e_nu_star = nu_star * math.hypot(e_nu / nu, 0.5 * eT / T) if nu > 0 else 0.0
        minima = _read_histo_minima(files.histo)
        dmin = float(np.nanmin(minima)) if np.any(np.isfinite(minima)) else 1.0
        max_overlap = 1.0 - dmin
        mean_block_overlap = float(np.nanmean(1.0 - minima)) if np.any(np.isfinite(minima)) else 0.0
        if max_overlap > MAX_OVERLAP:
            raise LammpsRunError(f"closest approach {dmin:.4g} d: overlap {max_overlap:.3g} d > "
                                 f"{MAX_OVERLAP} d, the spheres are too soft for this flow "
                                 f"(raise --stiffness above {s.stiffness:.3g})")
        # the dashpot's dissipation per volume and time, from the pair forces (independent of the
        # stress: the energy-balance check compares it with −P_xy γ̇)
        diss = None
        if files.pairs.exists() and not s.rough:
            eta = dashpot_coefficient(s.e_n, s.stiffness)
            p_steps, p_power = _read_pair_dissipation(files.pairs, s.stiffness, eta)
            rows = _rows_of(p_steps, ave[:, 0].astype(np.int64), p_power / volume)
            diss = block_mean_se(rows, nb)
        # drift check: first vs second half of the production run, in units of the combined error
        half = ave.shape[0] // 2
        t1, e1 = block_mean_se(ave[:half, 1], max(2, nb // 2))
        t2, e2 = block_mean_se(ave[half:, 1], max(2, nb // 2))
        drift = float((t2 - t1) / math.hypot(e1, e2)) if math.hypot(e1, e2) > 0 else 0.0
        # the phases run in segments between box flips: sum their loop times and steps
        eq_loops, prod_loops = info["loops"]["equilibrate"], info["loops"]["produce"]
        ranks = prod_loops[0][1] if prod_loops else 1
        prod_wall = sum(lp[0] for lp in prod_loops) if prod_loops else wall
        prod_steps = sum(lp[2] for lp in prod_loops) if prod_loops else s.steps(s.produce_strain)
        eq_wall = sum(lp[0] for lp in eq_loops)
        eq_steps = sum(lp[2] for lp in eq_loops)
        # CPU seconds per phase: LAMMPS runs in a child process, whose CPU time is known only in
        # total once it has exited (parent + children): split it in proportion to the phases'
        # loop times (the parent's own CPU time at the phase marks would leave out the child)
        tot = eq_wall + prod_wall
        eq_cpu, prod_cpu = (cpu * eq_wall / tot, cpu * prod_wall / tot) if tot > 0 else (0, 0)
        strain = prod_steps * dt * s.shear_rate
        eq_strain = eq_steps * dt * s.shear_rate
        observables = {
            "T": T, "T_rot": T_rot, "omega_mean": w_mean,
            "pressure": mp, "shear_stress": -P[3], "compressibility": mp / (n_atoms / volume * T),
            "stress": {"total": _tensor(P), "kinetic": _tensor(Pk), "collisional": _tensor(Pv)},
            "collision_rate": coll_rate, "nu": nu, "nu_star": nu_star,
            "coordination": z, "contacts_per_particle": z / 2.0,
            "shear_work": -P[3] * s.shear_rate,
        }
        errors = {
            "T": eT, "T_rot": eT_rot, "pressure": ep, "shear_stress": eP[3],
            "compressibility": mp / (n_atoms / volume * T) * math.hypot(ep / mp, eT / T),
            "stress": {"total": _tensor(eP), "kinetic": _tensor(ePk), "collisional": _tensor(ePv)},
            "collision_rate": e_coll, "nu": e_nu, "nu_star": e_nu_star,
            "coordination": ez, "contacts_per_particle": ez / 2.0,
            "shear_work": eP[3] * s.shear_rate,
        }
        diagnostics = {
            "tc": s.tc, "dt": dt, "steps_per_contact": s.tc / dt,
            "contact_time_fraction": s.contact_time_fraction,
            "kt_ratio": s.kt_ratio, "friction": s.friction if s.rough else 0.0,
            "overlaps": z * n_atoms / 2.0, "max_overlap": max_overlap,
            "mean_block_max_overlap": mean_block_overlap,
            "mean_peculiar_vx": float(np.mean(smp[:, 3])),
            "contact_start_undercount_bound": coll_rate * sample_dt,
            # Little's law: contacts per sphere = contact-start rate per sphere × mean duration
            "mean_contact_duration": z / coll_rate if coll_rate > 0 else None,
            "T_drift_sigma": drift, "n_block_averages": int(ave.shape[0]),
            "volume": volume, "n_atoms": n_atoms,
            "lammps_command": deck.command_text(self.variables()),
            "collapse_guard_collisions": 0,
            # per-block series for the steady-state and decorrelation checks: the n_blocks
            # blocks the errors above come from
            "blocks": {"T": equal_blocks(ave[:, 1], nb).tolist(),
                       "shear_stress": (-equal_blocks(ave[:, 6], nb)).tolist()},
        }
        if diss is not None:
            observables["dissipation"], errors["dissipation"] = float(diss[0]), float(diss[1])
            diagnostics["dissipation_samples"] = int(p_steps.size)
        cost = {
            "wall_s": wall, "cpu_s": cpu, "steps": int(eq_steps + prod_steps),
            "wall_s_equilibrate": eq_wall, "wall_s_produce": prod_wall,
            "wall_s_per_strain": prod_wall / strain if strain > 0 else None,
            # the dynamics alone (equilibration: no every-step stress / contact sampling)
            "wall_s_per_strain_dynamics": eq_wall / eq_strain if eq_strain > 0 else None,
            # CPU seconds: the cost on a shared machine (MPI: all ranks)
            "cpu_s_per_strain": prod_cpu / strain if strain > 0 else None,
            "cpu_s_per_strain_dynamics": eq_cpu / eq_strain if eq_strain > 0 else None,
            "ns_per_atom_step": 1e9 * prod_wall * ranks / (prod_steps * n_atoms)
            if prod_steps else None,
            "mpi_ranks": int(self.mpi or 1), "threads_per_rank": 1,
            "collisions": coll_rate * n_atoms / 2.0 * strain / s.shear_rate,
        }
        cost["collisions_per_s"] = cost["collisions"] / prod_wall if prod_wall > 0 else None
        return finish(make_result("lammps", self._scene_dict(), observables, errors, diagnostics,
                                  cost, started=started))


def run_scene(scene: LammpsScene, **kwargs) -> dict[str, Any]:
    """Run ``scene`` in LAMMPS and return its result document (see :class:`LammpsRun`)."""
    return LammpsRun(scene, **kwargs).run()

"""The library side of the workflows (``workflows/*.py``, the scripts that reproduce the papers).

A workflow declares its points, the analyses and the figures; what it computes with, and what the
tests check, lives here:

* :mod:`~hybridshear.workflow.protocol` — points through the sweep store (:func:`run_in_store`,
  :func:`adopt` for cached documents of before the store, :func:`stored`), the shared command
  line (:func:`workflow_arguments`, :func:`deadline`) and :func:`run_points` (run, analyse and
  time every point).
* :mod:`~hybridshear.workflow.dynamics` — seed 001 dynamics: two-stage EDMD trajectories, MSD /
  F_s / VACF analysis, the two-route checks (with :mod:`~hybridshear.workflow.dynamics_figures`
  and :mod:`~hybridshear.workflow.dynamics_report`).
* :mod:`~hybridshear.workflow.sheared_states` — seed 001 steady states from a sweep store: a
  family's documents, the ν* fit (Table 2), the kinetic-theory ratios; beside it
  :mod:`~hybridshear.workflow.sheared_paper` (the paper's Tables 1 and 2, the families),
  :mod:`~hybridshear.workflow.sheared_table1` (the Table 1 grid and walk past the paper's φ_max),
  :mod:`~hybridshear.workflow.sheared_tables` (the families judged now, the Table 1 rows, the
  Table 2 fits and CSVs), :mod:`~hybridshear.workflow.sheared_figures` and
  :mod:`~hybridshear.workflow.sheared_report`.
* :mod:`~hybridshear.workflow.crosscheck` — EDMD against DSMC, LAMMPS and Carnahan–Starling.
* :mod:`~hybridshear.workflow.viscosity` — η* of the driven USF by EDMD against the Enskog DSMC.
* :mod:`~hybridshear.workflow.speed` — speed against accuracy: rows, labels, the Pareto front.
* :mod:`~hybridshear.workflow.atlas` — the speed–accuracy atlas: design, 1/N-extrapolated
  references, the ordered points of its sweep store, rows against the references (with
  :mod:`~hybridshear.workflow.atlas_figures` and :mod:`~hybridshear.workflow.atlas_report`).

Modules are imported on use (``from hybridshear.workflow import dynamics``); none imports the CLI.
"""

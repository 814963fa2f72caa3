"""hybridshear.workflow.sheared_paper: the paper's tables are consistent with each other."""
from hybridshear.workflow import sheared_paper as P


def test_every_family_has_both_tables_and_the_table2_families_are_smooth_and_e_t_1():
    assert set(P.FAMILIES) == set(P.PAPER_T1) == set(P.PAPER_T2) and len(P.FAMILIES) == 14
    assert set(P.TABLE2_FAMILIES) == {k for k in P.FAMILIES if k[1] in (-1.0, 1.0)}
    # seed 001: the fits' φ_ad lie between 0.58 and random close packing, their a near 1–2.4
    assert all(0.58 < P.PAPER_T2[k][0] < 0.64 and 0.9 < P.PAPER_T2[k][1] < 2.4
               for k in P.FAMILIES)


def test_paper_top_rounds_down_to_the_001_grid():
    assert P.paper_top(0.98, -1.0) == 0.63          # 0.63 · 100 = 62.99999… is 63
    assert P.paper_top(0.95, 1.0) == 0.59
    assert P.paper_top(0.60, 1.0) == 0.56

"""Which MD replicas enter the replica mean of the η* cross-check."""
from hybridshear.workflow.viscosity import usable


def _doc(status, failed=()):
    checks = [{"name": n, "passed": False} for n in failed] + [{"name": "overlaps", "passed": True}]
    return {"status": status, "checks": checks}


def test_ok_and_error_only_warnings_are_used():
    assert usable(_doc("ok"))
    # the block error is doubted, the value is not: the replica scatter gives the error
    assert usable(_doc("warning", ["decorrelation_eta_star"]))


def test_warnings_on_the_value_and_failures_are_not_used():
    assert not usable(_doc("warning", ["decorrelation_eta_star", "ordering_Q6"]))
    assert not usable(_doc("warning", ["lambda_window"]))
    assert not usable(_doc("warning"))           # a warning that names no failed check
    assert not usable(_doc("failed"))

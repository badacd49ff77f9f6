"""Fixtures shared by the physics tests."""
import pytest


@pytest.fixture(scope="module")
def hessian16():
    """Central-difference Hessian of a relaxed 16-cell tissue (Poisson seed 3, p0 = 3.1)."""
    from spvmpi.engine.params import ModelParams
    from spvmpi.studies import normal_modes as study_nm
    from spvmpi.studies import relaxed_tissue as rt
    t = rt.relaxed(16, 3.1, 3)
    H, _ = study_nm.hessian(t, ModelParams(p0=3.1))
    return H

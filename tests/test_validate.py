"""Every FMU the project builds passes fmpy's validation (schema, names, ModelStructure, units)."""
import zipfile

import pytest
from fmpy.validation import validate_fmu
from fmpy import read_model_description

from conftest import PRODUCT_FMUS, TEST_FMUS, fmu_path


@pytest.mark.parametrize("name", PRODUCT_FMUS + TEST_FMUS)
def test_fmpy_validate_finds_no_problem(name):
    assert validate_fmu(fmu_path(name)) == []


@pytest.mark.parametrize("name", PRODUCT_FMUS + TEST_FMUS)
def test_archive_layout(name):
    md = read_model_description(fmu_path(name))
    files = zipfile.ZipFile(fmu_path(name)).namelist()
    assert "modelDescription.xml" in files
    assert f"binaries/linux64/{md.coSimulation.modelIdentifier}.so" in files
    assert "documentation/index.html" in files
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
        assert v.description, f"{v.name} is undocumented"

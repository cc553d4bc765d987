"""The systems in other SSP tools: libcosim's own SSP reader loads target/ssp/rockskip.ssp's
three FMUs and 68 connections and steps the system (the planner starts its approach, the rock
rests on the table); the SSDs are valid against the SSP 1.0 schema (systems/schema/) and carry
the annotation OMSimulator needs; fmpy's experimental `fmpy.ssp.simulate_ssp` is shown to hand
the FMUs zeros at the first step (docs/other-tools.md)."""
import zipfile

import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from lxml import etree

from conftest import ROOT, TARGET

MS = 1_000_000


def test_libcosim_runs_the_rockskip_ssp():
    ssp = TARGET / "ssp" / "rockskip.ssp"
    assert ssp.is_file(), "run scripts/build-fmus.sh"
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=MS)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer=observer)
    assert ex.simulate_until(target_time=300 * MS)
    names = {}
    for i in range(3):
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
        names[i] = refs
    arm = next(i for i, r in names.items() if "rock.grasped" in r)
    planner = next(i for i, r in names.items() if "plan.ok" in r)
    z = observer.last_real_values(slave_index=arm, variable_references=[names[arm]["rock.p[3]"]])[0]
    phase = observer.last_integer_values(slave_index=planner,
                                         variable_references=[names[planner]["phase"]])[0]
    print(f"libcosim, rockskip.ssp, 0.3 s: planner phase {phase}, rock z {z:.4f} m")
    assert phase == 0
    assert abs(z - 0.2575) < 1e-3


# --- the SSDs against the SSP 1.0 schema, and the annotations other tools need -------------

SCHEMA = ROOT / "systems" / "schema" / "SystemStructureDescription.xsd"
SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}


def ssds():
    """(label, parsed SSD) of the checked-in systems and of the packaged SSPs."""
    out = []
    for name in ("rockskip", "launcher"):
        out.append((f"systems/{name}", etree.parse(str(ROOT / "systems" / name / "SystemStructure.ssd"))))
        ssp = TARGET / "ssp" / f"{name}.ssp"
        assert ssp.is_file(), "run scripts/build-fmus.sh"
        with zipfile.ZipFile(ssp) as z:
            out.append((f"{name}.ssp", etree.fromstring(z.read("SystemStructure.ssd")).getroottree()))
    return out


def test_the_ssds_are_valid_ssp_1_0():
    schema = etree.XMLSchema(etree.parse(str(SCHEMA)))
    for label, doc in ssds():
        assert schema.validate(doc), f"{label}: {schema.error_log}"
    # the check can fail: a connector of an unknown kind, a misplaced element
    for label, doc in ssds()[:1]:
        bad = etree.fromstring(etree.tostring(doc))
        bad.find(".//ssd:Connector", SSD_NS).set("kind", "sideways")
        assert not schema.validate(bad)
        bad = etree.fromstring(etree.tostring(doc))
        system = bad.find("ssd:System", SSD_NS)
        system.insert(0, etree.Element(f"{{{SSD_NS['ssd']}}}DefaultExperiment"))
        assert not schema.validate(bad)


def test_the_ssds_carry_omsimulators_annotation_with_the_systems_step():
    for label, doc in ssds():
        master = doc.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']"
                          "/oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", SSD_NS)
        assert master is not None, label
        assert float(master.get("stepSize")) == 1e-3, label
        experiment = doc.find("ssd:DefaultExperiment", SSD_NS)
        assert float(experiment.get("startTime")) == 0.0 and float(experiment.get("stopTime")) > 20


def test_fmpy_ssp_hands_the_fmus_zeros_at_the_first_step(capsys):
    """fmpy 0.3.32's `simulate_ssp` (fmpy/ssp/simulation.py) sets every connector's value to
    0.0, instantiates and initialises the FMUs without reading their outputs, and at each
    step first sets every input from the connector values: at the first step every input is
    0.0 whatever the outputs it is connected to say. The arm's outputs after initialisation
    are a valid pose (read here through fmpy), yet the water FMU receives the quaternion
    (0, 0, 0, 0) and refuses the step, saying so. Not ours to fix: the FMUs refuse an invalid
    input rather than guess (docs/other-tools.md)."""
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp.simulation import simulate_ssp

    from conftest import Captured

    arm = Captured("arm").instantiate()
    arm.fmu.setupExperiment(startTime=0.0)
    arm.fmu.enterInitializationMode()
    arm.fmu.exitInitializationMode()
    quat = arm.fmu.getReal([arm.vr[f"rock.quat[{i}]"] for i in range(1, 5)])
    arm.fmu.terminate()
    arm.fmu.freeInstance()
    assert quat == pytest.approx([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_ssp(str(TARGET / "ssp" / "launcher.ssp"), stop_time=0.01, step_size=1e-3)
    printed = capsys.readouterr().out
    assert "step from t = 0 failed: rock.quat = (0, 0, 0, 0) is not a rotation" in printed, printed

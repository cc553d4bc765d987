"""The systems in other SSP tools: libcosim's own SSP reader loads target/ssp/rockskip.ssp's
three FMUs and 69 connections and steps the system (the planner starts its approach, the rock
rests on the table); the SSDs are valid against the SSP 1.0 schema (systems/schema/) and carry
the annotation OMSimulator needs; fmpy's experimental `fmpy.ssp.simulate_ssp` is shown to hand
the FMUs zeros at the first step (docs/other-tools.md)."""
import csv
import subprocess
import zipfile

import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from lxml import etree

from conftest import ROOT, TARGET

MS = 1_000_000


def libcosim(name):
    """libcosim's execution of target/ssp/NAME.ssp at 1 ms with a last-value observer, and
    each slave's variable references by name."""
    ssp = TARGET / "ssp" / f"{name}.ssp"
    assert ssp.is_file(), "run scripts/build-fmus.sh"
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=MS)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer=observer)
    names = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
             for i in range(ex.num_slaves())}
    return ex, observer, names


def slave(names, variable):
    """The index of the slave that has `variable` (each FMU has one of its own)."""
    return next(i for i, r in names.items() if variable in r)


def test_libcosim_runs_the_rockskip_ssp():
    """libcosim runs the system; it ignores FMI 2.0 Enumeration variables (its log says so:
    the planner's `phase`, the robot, hand and water model), so what is observed is the rest:
    the planned throw and the rock on the table."""
    ex, observer, names = libcosim("rockskip")
    assert "phase" not in names[slave(names, "plan.ok")], "libcosim now reads Enumerations"
    assert ex.simulate_until(target_time=300 * MS)
    arm, planner = slave(names, "rock.grasped"), slave(names, "plan.ok")
    z = observer.last_real_values(slave_index=arm, variable_references=[names[arm]["rock.p[3]"]])[0]
    ok, = observer.last_boolean_values(slave_index=planner, variable_references=[names[planner]["plan.ok"]])
    grasped, = observer.last_boolean_values(slave_index=arm, variable_references=[names[arm]["rock.grasped"]])
    print(f"libcosim, rockskip.ssp, 0.3 s: plan ok {ok}, grasped {grasped}, rock z {z:.4f} m")
    assert ok and not grasped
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


def test_the_checked_in_ssds_are_what_the_generator_writes(tmp_path):
    """systems/*/SystemStructure.ssd against scripts/gen-rockskip-ssd.py's output (the
    connections themselves are checked against the FMUs' variable tables in
    orchestrator/skipsim/tests/contract.rs); and the check does fail on a changed copy."""
    gen = ROOT / "scripts" / "gen-rockskip-ssd.py"
    r = subprocess.run(["python3", str(gen), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # a copy of the tree with one connector renamed in the rock-skipping SSD
    (tmp_path / "scripts").mkdir()
    (tmp_path / "scripts" / gen.name).write_text(gen.read_text())
    for name in ["rockskip", "launcher"]:
        (tmp_path / "systems" / name).mkdir(parents=True)
        text = (ROOT / "systems" / name / "SystemStructure.ssd").read_text()
        if name == "rockskip":
            assert 'name="rock.f_ext[1]"' in text
            text = text.replace('name="rock.f_ext[1]"', 'name="rock.force[1]"', 1)
        (tmp_path / "systems" / name / "SystemStructure.ssd").write_text(text)
    r = subprocess.run(["python3", str(tmp_path / "scripts" / gen.name), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "systems/rockskip/SystemStructure.ssd" in r.stderr
    assert "launcher" not in r.stderr, r.stderr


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


# --- the same system in libcosim and in skipsim ---------------------------------------------

def skipsim_jacobi(tmp_path, name, outputs, stop):
    """skipsim run of target/ssp/NAME.ssp with libcosim's algorithm (Jacobi: every FMU steps
    from the outputs of the step before) at 1 ms: the record."""
    ssp = TARGET / "ssp" / f"{name}.ssp"
    scenario = tmp_path / "jacobi.toml"
    scenario.write_text(f'system = "{ssp}"\nstop_time = {stop}\noutputs = {outputs!r}\n'
                        '[step]\nmode = "fixed"\nsize = 1e-3\ncoupling = "jacobi"\n'.replace("'", '"'))
    r = subprocess.run([str(TARGET / "release" / "skipsim"), "run", str(scenario), "--out",
                        str(tmp_path / "out"), "--quiet", "--no-replay"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "out" / "results.csv") as f:
        return list(csv.DictReader(f))


def test_libcosim_and_skipsim_run_the_pick_and_throw_alike(tmp_path):
    """rockskip.ssp with its FMUs' defaults (the 0.25 kg puck thrown at 3 m/s) in libcosim to
    the first contact with the water, against skipsim with the same coupling: the same
    milestones, each within 100 ms: the fingers first holding the rock (the drag), the throw starting (the
    planner's `release.time` set), the release (the fingers let go) and the first contact.
    (libcosim ignores FMI 2.0 Enumerations, so the planner's `phase` is not compared.) The two
    runs start apart by the rounding of their initialisations, and threshold crossings of the
    sliding and squeezed contacts turn that into whole control steps (the drag's end: the puck
    pushed to the table's edge). Measured: 0-42 ms. Before the planner's finger-stillness test
    became a band (20 um) instead of a rate, the contacts' chatter could delay the grasp by
    0.1-0.4 s in one run and not the other, or time it out and retry it."""
    ex, observer, names = libcosim("rockskip")
    arm, planner, water = slave(names, "rock.grasped"), slave(names, "plan.ok"), slave(names, "wetted_area")

    def milestones(grasped, release_time, contact):
        """Which milestone a state has reached: the number passed so far."""
        return [grasped, release_time >= 0.0, release_time >= 0.0 and not grasped, contact]

    labels = ["held", "throw", "release", "contact"]
    theirs = {}
    for k in range(1, 25_000):
        assert ex.step()
        g, = observer.last_boolean_values(slave_index=arm, variable_references=[names[arm]["rock.grasped"]])
        rt, = observer.last_real_values(slave_index=planner, variable_references=[names[planner]["release.time"]])
        c, = observer.last_boolean_values(slave_index=water, variable_references=[names[water]["contact"]])
        for label, reached in zip(labels, milestones(g, rt, c)):
            if reached and label not in theirs:
                theirs[label] = k * 1e-3
        if c:
            break
    assert "contact" in theirs, "libcosim: the stone never reached the water"
    rows = skipsim_jacobi(tmp_path, "rockskip", ["arm.rock.grasped", "planner.release.time", "water.contact"],
                          theirs["contact"] + 0.5)
    ours = {}
    for r in rows:
        reached = milestones(float(r["arm.rock.grasped"]) > 0.5, float(r["planner.release.time"]),
                             float(r["water.contact"]) > 0.5)
        for label, x in zip(labels, reached):
            if x and label not in ours:
                ours[label] = float(r["time"])
    print(f"libcosim {theirs}")
    print(f"skipsim  {ours}")
    assert list(ours) == labels and list(theirs) == labels
    for label in labels:
        assert abs(theirs[label] - ours[label]) <= 0.1, f"{label}: libcosim {theirs[label]} s, skipsim {ours[label]} s"

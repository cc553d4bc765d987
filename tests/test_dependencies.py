"""The model descriptions' ModelStructure against the FMUs' behaviour (issue 19), for all three
FMUs, through fmpy: perturb one input (or, in initialisation mode, one parameter) at a time and
read every output again at the same time instant, without a step.

- Outputs: an output that changes must list the input in its `dependencies`; a Real output
  must change with every input it lists (so the lists are exact), at a generic state (the
  water's stone tilted, moving and half immersed).
- InitialUnknowns, in initialisation mode: an output that changes with an input or a
  parameter must list it; the arm's initial state depends on no input at all (a tool sees no
  algebraic loop through it)."""
import numpy as np
import pytest

from conftest import Captured

# a generic state of the water's stone: tilted, moving in every direction, half immersed
WATER_START = {"rock.p[1]": 0.3, "rock.p[2]": -0.2, "rock.p[3]": 0.004,
               "rock.quat[1]": 0.98, "rock.quat[2]": 0.05, "rock.quat[3]": -0.17, "rock.quat[4]": 0.06,
               "rock.v[1]": 3.0, "rock.v[2]": 0.4, "rock.v[3]": -0.8,
               "rock.w[1]": 1.0, "rock.w[2]": -2.0, "rock.w[3]": 30.0,
               "force_point": 2}
# states the outputs are probed at: a dependency must show in one of them (one state can hide
# one by symmetry: with the seed model the torque's z component does not move with v_z there)
STATES = {"water": [dict(WATER_START, model=m) for m in (1, 2, 3, 4)], "arm": [{}], "planner": [{}]}
STARTS = {"water": WATER_START, "arm": {}, "planner": {}}


def values(c, variables):
    out = {}
    for v in variables:
        if v.type == "Real":
            out[v.name] = c.fmu.getReal([v.valueReference])[0]
        elif v.type in ("Integer", "Enumeration"):
            out[v.name] = c.fmu.getInteger([v.valueReference])[0]
        elif v.type == "Boolean":
            out[v.name] = c.fmu.getBoolean([v.valueReference])[0]
    return out


def set_value(c, v, x):
    if v.type == "Real":
        c.fmu.setReal([v.valueReference], [x])
    elif v.type in ("Integer", "Enumeration"):
        c.fmu.setInteger([v.valueReference], [int(x)])
    elif v.type == "Boolean":
        c.fmu.setBoolean([v.valueReference], [bool(x)])


def start(c, v):
    return {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool}[v.type](v.start)


def perturbed(v, x):
    """A nearby value inside the variable's range."""
    if v.type != "Real":
        return None
    d = 1e-3 * (1.0 + abs(x))
    hi = float(v.max) if v.max is not None else np.inf
    lo = float(v.min) if v.min is not None else -np.inf
    return x + d if x + d <= hi else (x - d if x - d >= lo else None)


def changed_outputs(c, outputs, knowns, current):
    """For each known (name -> variable): the outputs that change when it alone is nudged."""
    base = values(c, outputs)
    found = {}
    for name, v in knowns.items():
        x = current[name]
        y = perturbed(v, x)
        if y is None:
            continue
        set_value(c, v, y)
        now = values(c, outputs)
        set_value(c, v, x)
        assert values(c, outputs) == pytest.approx(base, rel=1e-12, abs=1e-15), f"{name} restored"
        found[name] = {o for o in now if now[o] != pytest.approx(base[o], rel=1e-12, abs=1e-15)}
    return found


def observe(name, state):
    """(the model description, for each input the outputs that move with it) at `state`."""
    c = Captured(name).instantiate()
    md = c.md
    by_name = {v.name: v for v in md.modelVariables}
    inputs = {v.name: v for v in md.modelVariables if v.causality == "input"}
    outputs = [u.variable for u in md.outputs]
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    for k, x in state.items():
        set_value(c, by_name[k], x)
    c.fmu.exitInitializationMode()
    c.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    current = {k: (c.fmu.getReal([v.valueReference])[0] if v.type == "Real" else start(c, v))
               for k, v in inputs.items()}
    found = changed_outputs(c, outputs, inputs, current)
    c.fmu.terminate()
    c.fmu.freeInstance()
    return md, {o.name: {i for i, outs in found.items() if o.name in outs} for o in outputs}


@pytest.mark.parametrize("name", ["water", "arm", "planner"])
def test_outputs_depend_on_exactly_the_inputs_they_list(name):
    seen = {}
    for state in STATES[name]:
        md, observed = observe(name, state)
        declared = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}
        for o, found in observed.items():
            extra = found - declared[o]
            assert not extra, f"{name}.{o} changes with {sorted(extra)}, not declared ({state})"
            seen.setdefault(o, set()).update(found)
    for u in md.outputs:
        o = u.variable
        if o.type == "Real":
            missing = declared[o.name] - seen[o.name]
            assert not missing, f"{name}.{o.name} declares {sorted(missing)} but does not change with them"
    direct = sum(len(s) for s in seen.values())
    print(f"{name}: {len(md.outputs)} outputs, {direct} direct dependencies seen, all declared")
    if name == "water":
        assert direct > 30, "the stone is in the water: its force depends on its state"
    else:
        assert direct == 0


@pytest.mark.parametrize("name", ["water", "arm", "planner"])
def test_initial_unknowns_depend_only_on_the_knowns_they_list(name):
    c = Captured(name).instantiate()
    md = c.md
    by_name = {v.name: v for v in md.modelVariables}
    knowns = {v.name: v for v in md.modelVariables
              if v.causality in ("input", "parameter") and v.type == "Real"}
    unknowns = [u.variable for u in md.initialUnknowns]
    declared = {u.variable.name: ({d.name for d in u.dependencies} if u.dependencies is not None
                                  else set(knowns)) for u in md.initialUnknowns}
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    current = {}
    for k, v in knowns.items():
        current[k] = STARTS[name].get(k, start(c, v))
        set_value(c, v, current[k])
    found = changed_outputs(c, unknowns, knowns, current)
    c.fmu.exitInitializationMode()
    c.fmu.terminate()
    c.fmu.freeInstance()
    for u in unknowns:
        changes = {k for k, outs in found.items() if u.name in outs}
        extra = changes - declared[u.name]
        assert not extra, f"{name}.{u.name} changes in initialisation with {sorted(extra)}, not declared"
    if name == "arm":
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        state = [u for u in md.initialUnknowns if not u.variable.name.startswith(("tau", "gripper.force"))]
        assert all(not ({d.name for d in u.dependencies} & inputs) for u in state)
        # and the declaration is not vacuous: q0 moves q, rock.p0 moves rock.p
        assert "q[2]" in found["q0[2]"] and "rock.p[3]" in found["rock.p0[3]"]
    print(f"{name}: {len(knowns)} Real knowns x {len(unknowns)} initial unknowns checked")

"""Algebraic-loop detection of the master on a direct-feedthrough cycle.

No combination of the shipped FMUs forms one (only UniaxialPlatform feeds an input straight
through: Fa, Fs -> at), so the model descriptions are stand-ins with fmpy's attribute names."""
from types import SimpleNamespace as NS

from shakefmu.cosim.master import find_algebraic_loop
from shakefmu.cosim.ssp import Component, Connection, System


def fake_fmu(inputs, outputs):
    """outputs: {name: [inputs it depends on]}"""
    ins = {n: NS(name=n, causality="input") for n in inputs}
    outs = [NS(variable=NS(name=o), dependencies=[ins[d] for d in deps]) for o, deps in outputs.items()]
    return NS(md=NS(outputs=outs, modelVariables=list(ins.values())))


def test_feedthrough_cycle_is_found_and_a_state_break_is_not():
    comps = [Component("a", "a.fmu"), Component("b", "b.fmu")]
    cons = [Connection(("a", "y"), ("b", "u")), Connection(("b", "z"), ("a", "x"))]
    s = System("loop", comps, cons, [], step=1e-3)
    both = {"a": fake_fmu(["x"], {"y": ["x"]}), "b": fake_fmu(["u"], {"z": ["u"]})}
    loop = find_algebraic_loop(s, both)
    assert loop is not None and loop[0] == loop[-1] and {"a.y", "b.z"} <= set(loop)
    # b's output from its state only: the same wiring is no loop
    broken = {"a": fake_fmu(["x"], {"y": ["x"]}), "b": fake_fmu(["u"], {"z": []})}
    assert find_algebraic_loop(s, broken) is None

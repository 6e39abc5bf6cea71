"""End-to-end test of `dmoc STUB -AMPL` with Pyomo: models are written by Pyomo's .nl
writer, solved by dmoc through the AMPL solver protocol, and the solution (primals, duals,
termination condition) is loaded back into Pyomo. Any failure raises, so the process exits
non-zero. Run by scripts/pyomo_e2e.sh (`make test`)."""

import math
import os
import sys

import pyomo.environ as pyo
from pyomo.opt import TerminationCondition

DMOC = os.environ["DMOC"]


def solver(**options):
    opt = pyo.SolverFactory("asl:dmoc", executable=DMOC)
    assert opt.available(exception_flag=False), f"dmoc not available at {DMOC}"
    for k, v in options.items():
        opt.options[k] = v
    return opt


def close(a, b, tol):
    return abs(a - b) <= tol * max(1.0, abs(b))


def hs071():
    m = pyo.ConcreteModel()
    m.x = pyo.Var(range(4), bounds=(1, 5), initialize=[1, 5, 5, 1])
    m.obj = pyo.Objective(expr=m.x[0] * m.x[3] * (m.x[0] + m.x[1] + m.x[2]) + m.x[2])
    m.prod = pyo.Constraint(expr=m.x[0] * m.x[1] * m.x[2] * m.x[3] >= 25)
    m.sphere = pyo.Constraint(expr=sum(m.x[i] ** 2 for i in range(4)) == 40)
    m.dual = pyo.Suffix(direction=pyo.Suffix.IMPORT)
    return m


def test_hs071():
    m = hs071()
    res = solver().solve(m, tee=False)
    tc = res.solver.termination_condition
    assert tc == TerminationCondition.optimal, tc
    obj = pyo.value(m.obj)
    assert close(obj, 17.0140173, 1e-7), obj
    x = [pyo.value(m.x[i]) for i in range(4)]
    for got, want in zip(x, [1.0, 4.74299963, 3.82114998, 1.37940829]):
        assert close(got, want, 1e-6), x
    # AMPL sign convention: d(objective)/d(rhs).
    assert close(m.dual[m.prod], 0.55229366, 1e-5), m.dual[m.prod]
    assert close(m.dual[m.sphere], -0.16146856, 1e-5), m.dual[m.sphere]
    print(f"hs071: objective {obj:.10g}, x {x}, duals {m.dual[m.prod]:.8g} {m.dual[m.sphere]:.8g}")


def test_maximize_with_range_and_functions():
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, None), initialize=0.5)
    m.y = pyo.Var(bounds=(0, None), initialize=0.5)
    m.e = pyo.Expression(expr=m.x * m.y)
    m.obj = pyo.Objective(expr=m.e + pyo.log(1 + m.x) + pyo.log(1 + m.y), sense=pyo.maximize)
    m.budget = pyo.Constraint(expr=pyo.inequality(-5, m.x + m.y, 2))
    m.dual = pyo.Suffix(direction=pyo.Suffix.IMPORT)
    res = solver().solve(m)
    assert res.solver.termination_condition == TerminationCondition.optimal
    x, y = pyo.value(m.x), pyo.value(m.y)
    # By symmetry the maximum on x + y <= 2 is at x = y = 1, objective 1 + 2 ln 2; with
    # x = y = b/2 the optimal value is b^2/4 + 2 ln(1 + b/2), so the dual is 1 + 1/2.
    assert close(x, 1.0, 1e-6) and close(y, 1.0, 1e-6), (x, y)
    assert close(pyo.value(m.obj), 1.0 + 2.0 * math.log(2.0), 1e-7), pyo.value(m.obj)
    assert close(m.dual[m.budget], 1.5, 1e-5), m.dual[m.budget]
    print(f"maximize: x={x:.8f} y={y:.8f} dual={m.dual[m.budget]:.8f}")


def test_options_reach_the_solver():
    m = hs071()
    res = solver(max_iter=2).solve(m, load_solutions=False)
    tc = res.solver.termination_condition
    assert tc == TerminationCondition.maxIterations, tc
    print(f"max_iter=2: termination {tc}")


def test_infeasible():
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, 1), initialize=0.5)
    m.obj = pyo.Objective(expr=(m.x - 3) ** 2)
    m.c = pyo.Constraint(expr=m.x**2 >= 4)
    res = solver().solve(m, load_solutions=False)
    tc = res.solver.termination_condition
    assert tc == TerminationCondition.infeasible, tc
    print(f"infeasible model: termination {tc}")


if __name__ == "__main__":
    tests = [v for k, v in sorted(globals().items()) if k.startswith("test_")]
    for t in tests:
        t()
    print(f"pyomo round trip: {len(tests)} tests passed")
    sys.exit(0)

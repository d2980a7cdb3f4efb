"""The paper's double integrator as a DynAbs model file (for the ``dynabs_di`` benchmark).

Not part of mtimdp: DynAbs (LAVA-LAB/DynAbs) loads it by name, so it must be copied into the
``models/`` folder of a DynAbs checkout (``cp benchmarks/dynabs/paper_di_models.py
$MTIMDP_DYNABS/models/``); the benchmark checks the copy is this file. Same model as
``configs/double_integrator_paper.yaml`` without its ``paper:`` section: x+ = A x + B u + w,
u in [-2, 4] x [-3, 3], w ~ N(0, 0.15 I), one step per abstraction step, [-11, 11]^2 in N x N
cells with their centres as target points, goal [-2, 2]^2, nothing critical.
"""

import core.preprocessing.master_classes as master
import numpy as np


class _DoubleIntegrator(master.LTI_master):
    cells = None  # per axis, set by the subclasses

    def __init__(self, args):
        master.LTI_master.__init__(self)
        self.lump = 1
        self.tau = 1
        self.A = np.array([[1.0, 1.0], [0.0, 1.0]])
        self.B = np.array([[0.5, 0.0], [0.0, 1.0]])
        self.Q = np.zeros((2, 1))
        self.state_variables = ["x_pos", "x_vel"]
        self.n, self.p = 2, 2
        self.noise = {"w_cov": 0.15 * np.eye(2)}

    def set_spec(self):
        spec = master.spec_master()
        spec.control["uMin"] = [-2, -3]
        spec.control["uMax"] = [4, 3]
        spec.partition["boundary"] = np.array([[-11, 11], [-11, 11]])
        spec.partition["number"] = [self.cells, self.cells]
        spec.targets["boundary"] = "auto"  # the cell centres
        spec.targets["number"] = "auto"
        spec.goal = [np.array([[-2, 2], [-2, 2]], dtype="object")]
        spec.critical = None
        spec.problem_type = "reachavoid"
        return spec


class double_integrator_22(_DoubleIntegrator):  # noqa: N801 (DynAbs's --model names)
    cells = 22


class double_integrator_44(_DoubleIntegrator):  # noqa: N801
    cells = 44

"""The paper's equations as pure, scalar-generic functions.

Every function here works on ``float``, ``AutoDiffXd`` and
``pydrake.symbolic.Expression`` arrays unless its docstring says otherwise
(the barrier gradients used by the NMPC are float-only, vectorised numpy).
Nothing in this package knows about Drake systems.
"""

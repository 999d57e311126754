"""Evaluating and converting ``pydrake.symbolic`` expressions, vectorised.

Two walks of an expression tree (``Expression.Unapply``):

- :class:`CompiledExpressions` (and :func:`evaluate_matrix`) computes
  expressions on numpy arrays (one value per sample: the sampled lower
  bounds) or on :class:`~analysis.interval.Interval` boxes (the certified
  upper bounds), with the same code;
- :func:`to_rational_function` turns an expression built from ``+ - * /``
  and integer powers into a ``RationalFunction``, so that two expressions
  are compared exactly (numerator of the difference), not at points.
"""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import (
    Expression,
    ExpressionKind,
    Polynomial,
    RationalFunction,
    Variable,
)

from analysis.interval import Interval

__all__ = [
    "CompiledExpressions",
    "evaluate_matrix",
    "to_rational_function",
    "is_zero_polynomial",
]


def _unary(name: str):
    """The operation on ``o[0]`` of the Interval method ``name``, or of
    numpy's function ``name`` for a number or an array."""
    numpy_function = getattr(np, name)

    def apply(o):
        a = o[0]
        return getattr(a, name)() if isinstance(a, Interval) else numpy_function(a)

    return apply


def _symmetric(name: str):
    """The operation on ``o[0], o[1]`` of a symmetric function (``minimum``,
    ``maximum``): the Interval method ``name`` of whichever operand is an
    Interval, else numpy's function ``name``."""
    numpy_function = getattr(np, name)

    def apply(o):
        a, b = o
        if isinstance(a, Interval):
            return getattr(a, name)(b)
        if isinstance(b, Interval):
            return getattr(b, name)(a)
        return numpy_function(a, b)

    return apply


def _power(base, exponent):
    if isinstance(base, Interval):
        return base**exponent
    return np.power(base, exponent)


def _as_expression(a):
    return a if isinstance(a, Expression) else Expression(a)


class CompiledExpressions:
    """An array of expressions compiled once into a straight-line program.

    The trees are walked once; identical sub-trees become one node
    (hash-consing on the node's kind and children), so each evaluation is
    one pass over the unique nodes with numpy or interval arithmetic.

    Args:
        M: an array of Expressions or floats. Supported: constants,
            variables, ``+ - * /``, powers with constant exponents, ``log``,
            ``exp``, ``sqrt``, ``abs``, ``min``, ``max``.

    Raises:
        ValueError: for any other operation.
    """

    def __init__(self, M):
        M = np.asarray(M, dtype=object)
        self.shape = M.shape
        self._nodes: list[tuple] = []
        self._index: dict[tuple, int] = {}
        self._outputs = [self._compile(_as_expression(e)) for e in M.reshape(-1)]

    def _node(self, key):
        if key not in self._index:
            self._index[key] = len(self._nodes)
            self._nodes.append(key)
        return self._index[key]

    def _compile(self, e: Expression) -> int:
        kind = e.get_kind()
        if kind == ExpressionKind.Constant:
            return self._node(("const", e.Evaluate()))
        _, args = e.Unapply()
        if kind == ExpressionKind.Var:
            return self._node(("var", args[0].get_id()))
        if kind == ExpressionKind.Pow:
            exponent = _as_expression(args[1])
            if exponent.get_kind() != ExpressionKind.Constant:
                raise ValueError(f"non-constant exponent in {e}")
            base = self._compile(_as_expression(args[0]))
            return self._node(("pow", base, exponent.Evaluate()))
        if kind not in _OPERATIONS:
            raise ValueError(f"evaluation does not support {kind} in {e}")
        children = tuple(self._compile(_as_expression(a)) for a in args)
        return self._node((kind.name, *children))

    def __call__(self, env: dict[Variable, object]):
        """Evaluates on ``env``.

        Args:
            env: maps each variable to a float, an array or an ``Interval``.

        Returns:
            A nested list of the shape of ``M``.
        """
        by_id = {v.get_id(): value for v, value in env.items()}
        values = []
        for node in self._nodes:
            op = node[0]
            if op == "const":
                values.append(node[1])
            elif op == "var":
                values.append(by_id[node[1]])
            elif op == "pow":
                values.append(_power(values[node[1]], float(node[2])))
            else:
                values.append(_OPERATIONS_BY_NAME[op]([values[i] for i in node[1:]]))
        flat = [values[i] for i in self._outputs]
        return np.array(flat + [None], dtype=object)[:-1].reshape(self.shape).tolist()


def _sum(operands):
    value = operands[0]
    for term in operands[1:]:
        value = value + term
    return value


def _product(operands):
    value = operands[0]
    for factor in operands[1:]:
        value = value * factor
    return value


_OPERATIONS = {
    ExpressionKind.Add: _sum,
    ExpressionKind.Mul: _product,
    ExpressionKind.Div: lambda o: o[0] / o[1],
    ExpressionKind.Log: _unary("log"),
    ExpressionKind.Exp: _unary("exp"),
    ExpressionKind.Sqrt: _unary("sqrt"),
    ExpressionKind.Abs: lambda o: abs(o[0]),
    ExpressionKind.Min: _symmetric("minimum"),
    ExpressionKind.Max: _symmetric("maximum"),
}
_OPERATIONS_BY_NAME = {kind.name: op for kind, op in _OPERATIONS.items()}


def evaluate_matrix(M, env: dict[Variable, object]):
    """Evaluates each entry of an array of expressions.

    Args:
        M: the expressions.
        env: as :meth:`CompiledExpressions.__call__`.

    Returns:
        A nested list of the shape of ``M``.
    """
    return CompiledExpressions(M)(env)


def to_rational_function(e) -> RationalFunction:
    """Converts a rational expression to a ``RationalFunction``.

    Args:
        e: an ``Expression`` (or a float).

    Raises:
        ValueError: if ``e`` has anything other than ``+ - * /`` and integer
            powers.
    """
    e = _as_expression(e)
    kind = e.get_kind()
    if kind == ExpressionKind.Constant:
        return RationalFunction(Polynomial(e))
    if kind == ExpressionKind.Var:
        return RationalFunction(Polynomial(e))
    _, args = e.Unapply()
    if kind in (ExpressionKind.Add, ExpressionKind.Mul):
        parts = [to_rational_function(a) for a in args]
        value = parts[0]
        for part in parts[1:]:
            value = value + part if kind == ExpressionKind.Add else value * part
        return value
    if kind == ExpressionKind.Div:
        return to_rational_function(args[0]) / to_rational_function(args[1])
    if kind == ExpressionKind.Pow:
        exponent = _as_expression(args[1])
        if exponent.get_kind() != ExpressionKind.Constant:
            raise ValueError(f"non-constant exponent in {e}")
        n = exponent.Evaluate()
        if n != int(n):
            raise ValueError(f"non-integer exponent in {e}")
        base = to_rational_function(args[0])
        value = RationalFunction(Polynomial(1.0))
        for _ in range(abs(int(n))):
            value = value * base
        return value if n >= 0 else RationalFunction(Polynomial(1.0)) / value
    raise ValueError(f"to_rational_function does not support {kind} in {e}")


def is_zero_polynomial(p: Polynomial, scale: float = 1.0, rtol: float = 1e-9) -> bool:
    """True if every coefficient of ``p`` is within ``rtol * scale`` of 0.

    The coefficients of derived and closed-form expressions differ by
    round-off only (the model divides by ``N``, ``6`` and so on), hence
    the tolerance relative to the size of the compared terms.

    Args:
        p: the polynomial.
        scale: the size of the compared terms.
        rtol: the relative tolerance.
    """
    coefficients = [c.Evaluate() for c in p.monomial_to_coefficient_map().values()]
    return all(abs(c) <= rtol * scale for c in coefficients)

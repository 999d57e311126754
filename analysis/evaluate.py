"""Evaluating and converting ``pydrake.symbolic`` expressions, vectorised.

Two walks of an expression tree (``Expression.Unapply``):

- :func:`evaluate` computes an expression on numpy arrays (one value per
  sample: the sampled lower bounds) or on :class:`~analysis.interval.Interval`
  boxes (the certified upper bounds), with the same code;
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

__all__ = ["evaluate", "evaluate_matrix", "to_rational_function", "is_zero_polynomial"]


def _log(a):
    return a.log() if isinstance(a, Interval) else np.log(a)


def _exp(a):
    return a.exp() if isinstance(a, Interval) else np.exp(a)


def _sqrt(a):
    return a.sqrt() if isinstance(a, Interval) else np.sqrt(a)


def _minimum(a, b):
    if isinstance(a, Interval):
        return a.minimum(b)
    if isinstance(b, Interval):
        return b.minimum(a)
    return np.minimum(a, b)


def _maximum(a, b):
    if isinstance(a, Interval):
        return a.maximum(b)
    if isinstance(b, Interval):
        return b.maximum(a)
    return np.maximum(a, b)


def _power(base, exponent):
    if isinstance(base, Interval):
        return base**exponent
    return np.power(base, exponent)


def _as_expression(a):
    return a if isinstance(a, Expression) else Expression(a)


def _by_id(env):
    """Keys variables by id (a ``Variable`` compares to a ``Formula``)."""
    return {v.get_id(): value for v, value in env.items()}


def _walk(e: Expression, env):
    kind = e.get_kind()
    if kind == ExpressionKind.Constant:
        return e.Evaluate()
    if kind == ExpressionKind.Var:
        return env[e.Unapply()[1][0].get_id()]
    _, args = e.Unapply()
    if kind == ExpressionKind.Add:
        value = args[0]
        for term in args[1:]:
            value = value + _walk(_as_expression(term), env)
    elif kind == ExpressionKind.Mul:
        value = args[0]
        for factor in args[1:]:
            value = value * _walk(_as_expression(factor), env)
    else:
        operands = [_walk(_as_expression(a), env) for a in args]
        if kind == ExpressionKind.Div:
            value = operands[0] / operands[1]
        elif kind == ExpressionKind.Pow:
            exponent = operands[1]
            if not np.isscalar(exponent):
                raise ValueError(f"non-constant exponent in {e}")
            value = _power(operands[0], float(exponent))
        elif kind == ExpressionKind.Log:
            value = _log(operands[0])
        elif kind == ExpressionKind.Exp:
            value = _exp(operands[0])
        elif kind == ExpressionKind.Sqrt:
            value = _sqrt(operands[0])
        elif kind == ExpressionKind.Abs:
            value = abs(operands[0])
        elif kind == ExpressionKind.Min:
            value = _minimum(operands[0], operands[1])
        elif kind == ExpressionKind.Max:
            value = _maximum(operands[0], operands[1])
        else:
            raise ValueError(f"evaluate does not support {kind} in {e}")
    return value


def evaluate(e, env: dict[Variable, object]):
    """Evaluates one expression on arrays or intervals.

    Parameters
    ----------
    e : Expression or float
        The expression. Supported: constants, variables, ``+ - * /``,
        powers with constant exponents, ``log``, ``exp``, ``sqrt``,
        ``abs``, ``min``, ``max``.
    env : dict
        Maps each variable of ``e`` to a value: a float, a numpy array
        (all of one shape: one sample per element) or an ``Interval``.

    Returns
    -------
    The value, of the type of the inputs (a constant expression returns a
    float).
    """
    return _walk(_as_expression(e), _by_id(env))


def evaluate_matrix(M, env: dict[Variable, object]):
    """Evaluates each entry of an array of expressions.

    Returns a nested list of the same shape as ``M`` (entries may be
    floats, arrays or intervals).
    """
    M = np.asarray(M, dtype=object)
    env = _by_id(env)
    flat = [_walk(_as_expression(e), env) for e in M.reshape(-1)]
    return np.array(flat, dtype=object).reshape(M.shape).tolist()


def to_rational_function(e) -> RationalFunction:
    """Converts a rational expression to a ``RationalFunction``.

    Raises
    ------
    ValueError
        If ``e`` has anything other than ``+ - * /`` and integer powers.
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
    the tolerance relative to the size ``scale`` of the compared terms.
    """
    coefficients = [c.Evaluate() for c in p.monomial_to_coefficient_map().values()]
    return all(abs(c) <= rtol * scale for c in coefficients)

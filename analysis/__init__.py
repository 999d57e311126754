"""Checks of the paper's claims on the model, and the verification report.

Symbolic derivations (``symbolic_g``), interval arithmetic (``interval``,
``evaluate``), Lipschitz bounds (``bracket``, ``lipschitz``,
``stage_cost_bounds``), the terminal set (``terminal_set``), closed loops
and the disturbance (``closed_loop``, ``disturbance``), stability
(``hover``, ``stability``),
typed findings collected by ``report`` and rendered by ``markdown`` (with
``markdown_derivation``, ``markdown_closed_loop`` and ``markdown_blocks``).
"""

__all__: list[str] = []

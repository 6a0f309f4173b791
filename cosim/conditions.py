"""Stop conditions: small boolean expressions over system variables.

Grammar (a safe subset of Python expressions): numbers, ``component.variable`` names,
``+ - * /``, comparisons ``< <= > >= == !=``, ``and or not``, and the functions
``abs min max``. Examples: ``plant.rollover >= 1``, ``abs(plant.LLT) >= 1``,
``wsm.alarm == 1 and plant.v < 0.5``.

Call order: ``Condition.parse(text)`` -> check ``condition.names`` against the system ->
``condition.evaluate(values)`` with ``values`` in the order of ``names``.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import ConditionError

# A dotted name whose parts may hold brackets, e.g. plant.Fn[1] or a.b.c
_NAME = re.compile(r"(?<![\w.])([A-Za-z_]\w*(?:\.[A-Za-z_][\w\[\]]*)+)")
_FUNCS = {"abs": abs, "min": min, "max": max}
_ALLOWED = (
    ast.Expression,
    ast.BoolOp,
    ast.And,
    ast.Or,
    ast.UnaryOp,
    ast.Not,
    ast.USub,
    ast.UAdd,
    ast.BinOp,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Compare,
    ast.Lt,
    ast.LtE,
    ast.Gt,
    ast.GtE,
    ast.Eq,
    ast.NotEq,
    ast.Call,
    ast.Name,
    ast.Load,
    ast.Constant,
)


@dataclass(frozen=True)
class Condition:
    """A parsed stop condition; ``names`` are the ``component.variable`` it reads."""

    text: str
    names: tuple[str, ...]
    _code: Any

    @staticmethod
    def parse(text: str) -> Condition:
        names: list[str] = []

        def repl(m: re.Match[str]) -> str:
            if m.group(1) not in names:
                names.append(m.group(1))
            return f"__v{names.index(m.group(1))}"

        expr = _NAME.sub(repl, text)
        try:
            tree = ast.parse(expr, mode="eval")
        except SyntaxError as err:
            raise ConditionError(f"stop condition '{text}' is not a valid expression: {err.msg}") from err
        for node in ast.walk(tree):
            if not isinstance(node, _ALLOWED):
                raise ConditionError(
                    f"stop condition '{text}': '{type(node).__name__}' is not allowed; use numbers, "
                    "component.variable names, + - * /, comparisons, and/or/not, abs/min/max"
                )
            if isinstance(node, ast.Name) and node.id not in _FUNCS and not node.id.startswith("__v"):
                raise ConditionError(
                    f"stop condition '{text}': '{node.id}' is not a 'component.variable' name"
                )
            if isinstance(node, ast.Call) and not (
                isinstance(node.func, ast.Name) and node.func.id in _FUNCS
            ):
                raise ConditionError(f"stop condition '{text}': only abs, min and max may be called")
            if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
                raise ConditionError(f"stop condition '{text}': only numeric constants are allowed")
        code = compile(tree, f"<stop condition {text}>", "eval")
        return Condition(text, tuple(names), code)

    def evaluate(self, values: Sequence[Any]) -> bool:
        env = dict(_FUNCS)
        env.update({f"__v{i}": v for i, v in enumerate(values)})
        return bool(eval(self._code, {"__builtins__": {}}, env))

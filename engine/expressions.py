"""Small arithmetic expressions over named fields, for ``--hessian-of`` (parsed, never eval'd).

Grammar (a whitelist of Python's ``ast``): numbers, field names, ``+ - * / **``, unary ``-``/``+``,
components ``f1[0]``, and the functions ``norm`` (Euclidean norm of a vector field's components),
``sqrt``, ``abs``, ``log`` (natural), ``log10``, ``exp``, ``min``/``max`` (element-wise, two
arguments). Example: the MMG supersonic file's Mach number is ``norm(f1)/f4``.
"""

import ast

import numpy as np

from .errors import SourceError

_BINARY = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}


def _norm(v):
    v = np.asarray(v, dtype=np.float64)
    return np.abs(v) if v.ndim == 1 else np.sqrt((v * v).sum(axis=1))


FUNCTIONS = {
    "norm": (_norm, 1),
    "sqrt": (np.sqrt, 1),
    "abs": (np.abs, 1),
    "log": (np.log, 1),
    "log10": (np.log10, 1),
    "exp": (np.exp, 1),
    "min": (np.minimum, 2),
    "max": (np.maximum, 2),
}


def evaluate(expression, fields):
    """Value of ``expression`` over ``fields`` (dict name -> array (N,) or (N, k)).

    Returns a float64 array. A name that is exactly a field is that field. Raises
    :class:`SourceError` for syntax errors, unknown names (listing the available fields) and
    anything outside the grammar.
    """
    text = str(expression).strip()
    if text in fields:
        return np.asarray(fields[text], dtype=np.float64)
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise SourceError(f"--hessian-of {text!r}: not a valid expression ({exc.msg} at column {exc.offset})") from None
    with np.errstate(all="ignore"):
        return np.asarray(_eval(tree.body, fields, text), dtype=np.float64)


def names_in(expression):
    """Field names an expression uses (for messages and meta)."""
    text = str(expression).strip()
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        return [text]
    return sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id not in FUNCTIONS})


def _available(fields):
    return ", ".join(fields) if fields else "(none)"


def _eval(node, fields, text):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name):
        if node.id not in fields:
            raise SourceError(f"--hessian-of {text!r}: unknown field {node.id!r}; available fields: {_available(fields)}")
        return np.asarray(fields[node.id], dtype=np.float64)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_eval(node.left, fields, text), _eval(node.right, fields, text))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _eval(node.operand, fields, text)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Subscript):
        base = _eval(node.value, fields, text)
        idx = node.slice
        if not (isinstance(idx, ast.Constant) and isinstance(idx.value, int)):
            raise SourceError(f"--hessian-of {text!r}: a component index must be an integer, as in f1[0]")
        if np.ndim(base) != 2 or not (0 <= idx.value < np.shape(base)[1]):
            raise SourceError(f"--hessian-of {text!r}: component [{idx.value}] does not exist (the field has {np.shape(base)[1] if np.ndim(base) == 2 else 1})")
        return base[:, idx.value]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        name = node.func.id
        if name not in FUNCTIONS:
            raise SourceError(f"--hessian-of {text!r}: unknown function {name!r}; allowed: {', '.join(FUNCTIONS)}")
        fn, arity = FUNCTIONS[name]
        if len(node.args) != arity:
            raise SourceError(f"--hessian-of {text!r}: {name} takes {arity} argument(s)")
        return fn(*[_eval(a, fields, text) for a in node.args])
    raise SourceError(
        f"--hessian-of {text!r}: {type(node).__name__} is not allowed; use numbers, field names, "
        f"+ - * / **, f[i] and {', '.join(FUNCTIONS)}"
    )

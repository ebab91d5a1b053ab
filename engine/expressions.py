"""Small arithmetic expressions over named fields, for ``--hessian-of`` and ``--domain`` (parsed,
never eval'd).

Grammar (a whitelist of Python's ``ast``): numbers, field names, ``+ - * / **``, unary ``-``/``+``,
components ``f1[0]``, and the functions ``norm`` (Euclidean norm of a vector field's components),
``sqrt``, ``abs``, ``log`` (natural), ``log10``, ``exp``, ``min``/``max`` (element-wise, two
arguments). Example: the MMG supersonic file's Mach number is ``norm(f1)/f4``.

Limits (hostile input gets a clear error, never a RecursionError or MemoryError): at most
:data:`MAX_LENGTH` characters, :data:`MAX_DEPTH` levels of nesting and :data:`MAX_NODES` terms;
numbers must fit a float64.
"""

import ast

import numpy as np

from .errors import SourceError

MAX_LENGTH = 1000  # characters
MAX_DEPTH = 200  # nesting of operations and calls (a sum of n terms nests n deep)
MAX_NODES = 2000  # syntax-tree nodes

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


def evaluate(expression, fields, option="--hessian-of"):
    """Value of ``expression`` over ``fields`` (dict name -> array (N,) or (N, k)).

    Returns a float64 array. A name that is exactly a field is that field. Raises
    :class:`SourceError` for syntax errors, unknown names (listing the available fields) and
    anything outside the grammar.
    """
    text = str(expression).strip()
    if text in fields:
        return np.asarray(fields[text], dtype=np.float64)
    tree = parse(text, option)
    with np.errstate(all="ignore"):
        return np.asarray(_eval(tree.body, fields, text, option), dtype=np.float64)


def _shown(text):
    return repr(text) if len(text) <= 60 else repr(text[:40] + "...") + f" ({len(text)} characters)"


def parse(text, option="--hessian-of"):
    """The ``ast`` of an expression, within the limits of the module docstring."""
    where = f"{option} {_shown(text)}"
    if len(text) > MAX_LENGTH:
        raise SourceError(f"{where}: the expression is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise SourceError(f"{where}: not a valid expression ({exc.msg} at column {exc.offset})") from None
    except (RecursionError, MemoryError):
        raise SourceError(f"{where}: the expression is nested too deeply (at most {MAX_DEPTH} levels)") from None
    # depth and size, iteratively (the evaluator recurses, so the depth must be bounded first)
    stack = [(tree.body, 1)]
    count = 0
    while stack:
        node, depth = stack.pop()
        count += 1
        if depth > MAX_DEPTH:
            raise SourceError(f"{where}: the expression is nested too deeply (at most {MAX_DEPTH} levels)")
        if count > MAX_NODES:
            raise SourceError(f"{where}: the expression has too many terms (at most {MAX_NODES} nodes)")
        if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
            try:
                float(node.value)
            except OverflowError:
                raise SourceError(f"{where}: the number {_shown(str(node.value))} is too large for a float") from None
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return tree


def names_in(expression):
    """Field names an expression uses (for messages and meta)."""
    text = str(expression).strip()
    try:
        tree = parse(text)
    except SourceError:
        return [text]
    return sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id not in FUNCTIONS})


def _available(fields):
    return ", ".join(fields) if fields else "(none)"


def _eval(node, fields, text, option):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name):
        if node.id not in fields:
            raise SourceError(
                f"{option} {_shown(text)}: unknown field {node.id!r}; available fields: {_available(fields)}"
            )
        return np.asarray(fields[node.id], dtype=np.float64)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_eval(node.left, fields, text, option), _eval(node.right, fields, text, option))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _eval(node.operand, fields, text, option)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Subscript):
        base = _eval(node.value, fields, text, option)
        idx = node.slice
        if not (isinstance(idx, ast.Constant) and isinstance(idx.value, int)):
            raise SourceError(f"{option} {_shown(text)}: a component index must be an integer, as in f1[0]")
        if np.ndim(base) != 2 or not (0 <= idx.value < np.shape(base)[1]):
            raise SourceError(
                f"{option} {_shown(text)}: component [{idx.value}] does not exist (the field has {np.shape(base)[1] if np.ndim(base) == 2 else 1})"
            )
        return base[:, idx.value]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        name = node.func.id
        if name not in FUNCTIONS:
            raise SourceError(f"{option} {_shown(text)}: unknown function {name!r}; allowed: {', '.join(FUNCTIONS)}")
        fn, arity = FUNCTIONS[name]
        if len(node.args) != arity:
            raise SourceError(f"{option} {_shown(text)}: {name} takes {arity} argument(s)")
        return fn(*[_eval(a, fields, text, option) for a in node.args])
    raise SourceError(
        f"{option} {_shown(text)}: {type(node).__name__} is not allowed; use numbers, field names, "
        f"+ - * / **, f[i] and {', '.join(FUNCTIONS)}"
    )

"""Straight-line programs over SymEngine expressions: building, simplification, counting, printing.

A :class:`Program` is what a recursive algorithm leaves behind when it runs over symbols: a list
of assignments ``t_k = expr`` (each intermediate quantity of the recursion gets a name, so that the
expressions stay small, as in FLEXROB's "customized symbolic" evaluation) and a list of outputs.
:meth:`Program.finish` then removes dead assignments, extracts common subexpressions (SymEngine's
``cse``) and orders everything so that each name is defined before use. The result, a
:class:`Code`, is counted by :func:`count_ops` and printed as C or Python by the same walker, so
the operation count is the count of the code that runs (the rule is in docs/codegen.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import symengine as se

__all__ = ["Program", "Code", "Ops", "count_ops", "print_expr", "python_function", "number"]


def number(value: float):
    """A model constant as a SymEngine number: exact 0, 1 and -1 (so products fold away), else a
    double."""
    value = float(value)
    if value == 0.0:
        return se.Integer(0)
    if value in (1.0, -1.0):
        return se.Integer(int(value))
    return se.RealDouble(value)


def _is_cheap(expr) -> bool:
    """Numbers, symbols and a number times a symbol are not worth a name of their own."""
    if expr.is_Number or expr.is_Symbol:
        return True
    if expr.is_Mul and len(expr.args) == 2:
        a, b = expr.args
        return (a.is_Number and b.is_Symbol) or (b.is_Number and a.is_Symbol)
    return False


class Program:
    """Recorder of the assignments an algorithm makes while it runs over symbols.

    Parameters
    ----------
    prefix : str
        Name prefix of the intermediate quantities.
    inline : bool
        True: :meth:`name` returns the expression itself (one big expression per output, as
        plain symbolic expansion produces); False: every non-trivial quantity gets a name.
    """

    def __init__(self, prefix: str = "t", inline: bool = False):
        self.prefix = prefix
        self.inline = inline
        self.assignments: list[tuple] = []
        self._cache: dict = {}

    def name(self, expr):
        """``expr``, or a new symbol standing for it (recorded as an assignment)."""
        if self.inline or _is_cheap(expr):
            return expr
        sym = self._cache.get(expr)
        if sym is None:
            sym = se.Symbol(f"{self.prefix}{len(self.assignments)}")
            self.assignments.append((sym, expr))
            self._cache[expr] = sym
        return sym

    def names(self, exprs) -> list:
        return [self.name(e) for e in exprs]

    def finish(self, outputs, inputs) -> "Code":
        """Dead-code elimination, common subexpressions, ordering (see the module docstring)."""
        live = _live_assignments(self.assignments, outputs)
        exprs = [e for _, e in live] + list(outputs)
        if exprs:
            replacements, reduced = se.cse(exprs)
        else:
            replacements, reduced = [], []
        k = len(live)
        assigns = [(s, r) for (s, _), r in zip(live, reduced[:k])] + list(replacements)
        assigns, outs = _power_bases(assigns, reduced[k:], self.prefix + "p")
        return Code(inputs=list(inputs), assignments=_topological(assigns), outputs=outs)


def _live_assignments(assignments, outputs) -> list:
    """The assignments the outputs need, in their recorded order."""
    need = set()
    for e in outputs:
        need |= e.free_symbols
    keep = []
    for sym, expr in reversed(assignments):
        if sym in need:
            keep.append((sym, expr))
            need |= expr.free_symbols
    return keep[::-1]


def _topological(assigns) -> list:
    """Order assignments so that every symbol is assigned before it is read."""
    defined = {s: e for s, e in assigns}
    done: set = set()
    order: list = []
    for sym, _ in assigns:
        stack = [(sym, False)]
        while stack:
            s, expanded = stack.pop()
            if s in done:
                continue
            if expanded:
                done.add(s)
                order.append((s, defined[s]))
                continue
            stack.append((s, True))
            for dep in defined[s].free_symbols:
                if dep in defined and dep not in done:
                    stack.append((dep, False))
    return order


@dataclass
class Ops:
    """Operation counts under the rule of docs/codegen.md."""

    trig: int = 0
    add: int = 0
    mul: int = 0
    div: int = 0
    sqrt: int = 0
    neg: int = 0

    def __iadd__(self, other: "Ops") -> "Ops":
        for k in ("trig", "add", "mul", "div", "sqrt", "neg"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        return self

    def as_dict(self) -> dict:
        return {"trig": self.trig, "add": self.add, "mul": self.mul, "div": self.div,
                "sqrt": self.sqrt, "neg": self.neg}


@dataclass
class Code:
    """Straight-line code: ``inputs`` (lists of symbols), ordered ``assignments``, ``outputs``."""

    inputs: list
    assignments: list
    outputs: list
    ops: Ops = field(default=None)

    def __post_init__(self):
        ops = Ops()
        for _, e in self.assignments:
            ops += count_ops(e)
        for e in self.outputs:
            ops += count_ops(e)
        self.ops = ops


# --------------------------------------------------------------------------------------------
# One walker, two uses: counting and printing (so the count is the count of the printed code)
# --------------------------------------------------------------------------------------------
def _split_mul(expr):
    """A product as (numeric coefficient, numerator factors, denominator factors)."""
    coeff = 1.0
    num, den = [], []
    for f in expr.args:
        if f.is_Number:
            coeff *= float(f)
        elif f.is_Pow and f.args[1].is_Number and float(f.args[1]) < 0:
            base, e = f.args
            den.append(base if float(e) == -1 else se.Pow(base, -e))
        else:
            num.append(f)
    return coeff, num, den


def _is_negative_term(expr) -> bool:
    if expr.is_Number:
        return float(expr) < 0
    if expr.is_Mul:
        return _split_mul(expr)[0] < 0
    return False


class _Walker:
    """Prints an expression (C or Python syntax) and counts its operations at the same time."""

    def __init__(self, lang: str):
        self.lang = lang
        self.ops = Ops()

    def number(self, value: float) -> str:
        text = repr(float(value))
        if text in ("inf", "-inf", "nan"):
            raise ValueError(f"cannot print the constant {text}")
        return text

    def expr(self, e) -> str:
        """Top level: a leading minus here is a real negation."""
        if _is_negative_term(e):
            self.ops.neg += 1
            return "-" + self.positive(e, -1.0)
        return self.positive(e, 1.0)

    def positive(self, e, sign: float) -> str:
        """``sign * e`` printed, where ``sign * e`` has no leading minus."""
        if e.is_Number:
            return self.number(sign * float(e))
        if e.is_Symbol:
            return e.name
        if e.is_Add:
            return "(" + self.add(e) + ")" if sign > 0 else "(" + self.add(-e) + ")"
        if e.is_Mul:
            return self.mul(e, sign)
        if sign < 0:
            raise AssertionError(f"no sign to absorb in {e}")
        if e.is_Pow:
            return self.pow(e)
        return self.function(e)

    def atom(self, e) -> str:
        """A factor: parenthesised unless it is a symbol, a positive number or a call."""
        text = self.expr(e)
        if e.is_Symbol or e.is_Function or (e.is_Number and float(e) >= 0) or e.is_Add:
            return text
        return "(" + text + ")"

    def add(self, e) -> str:
        terms = sorted(e.args, key=_is_negative_term)
        self.ops.add += len(terms) - 1
        first = terms[0]
        out = self.expr(first)
        for t in terms[1:]:
            if _is_negative_term(t):
                out += " - " + self.positive(t, -1.0)
            else:
                out += " + " + self.positive(t, 1.0)
        return out

    def product(self, factors) -> str:
        """Factors joined by '*', counting len - 1 multiplications (powers add their own)."""
        self.ops.mul += len(factors) - 1
        return "*".join(self.atom(f) for f in factors)

    def mul(self, e, sign: float) -> str:
        coeff, num, den = _split_mul(e)
        coeff *= sign
        if coeff < 0:
            raise AssertionError(f"negative product {e} printed as positive")
        factors = ([] if coeff == 1.0 else [se.RealDouble(coeff)]) + num
        text = self.product(factors) if factors else self.number(1.0)
        if den:
            self.ops.div += 1
            d = self.product(den)
            text = f"{text}/{d if len(den) == 1 and (den[0].is_Symbol or den[0].is_Function) else '(' + d + ')'}"
        return text

    def pow(self, e) -> str:
        base, ex = e.args
        x = float(ex)
        if x == 0.5:
            self.ops.sqrt += 1
            return f"{self.math('sqrt')}({self.expr(base)})"
        if x == int(x) and x >= 2:
            if _compound(base):
                if self.lang != "count":
                    raise AssertionError(f"power of a compound base {e} (not extracted)")
                self.ops.mul += int(x) - 1      # the base once, then x - 1 products
                return self.expr(base)
            return self.product([base] * int(x))
        if x == int(x) and x < 0:
            self.ops.div += 1
            return f"{self.number(1.0)}/({self.pow(se.Pow(base, -ex)) if x < -1 else self.expr(base)})"
        raise ValueError(f"cannot print the power {e}")

    def function(self, e) -> str:
        fname = type(e).__name__.lower()
        if fname not in ("sin", "cos"):
            raise ValueError(f"cannot print the function {e}")
        self.ops.trig += 1
        return f"{self.math(fname)}({self.expr(e.args[0])})"

    def math(self, fname: str) -> str:
        return f"math.{fname}" if self.lang == "py" else fname


def count_ops(expr) -> Ops:
    """Operation counts of one expression printed once (no sharing inside it)."""
    w = _Walker("count")
    w.expr(expr)
    return w.ops


def print_expr(expr, lang: str) -> str:
    """One expression as C (``lang='c'``) or Python (``'py'``) source."""
    return _Walker(lang).expr(expr)


def _compound(e) -> bool:
    return not (e.is_Symbol or e.is_Function or e.is_Number)


def _power_bases(assigns, outputs, prefix):
    """Give every compound base of an integer power its own name (so x**n prints as x*x*..)."""
    new = []
    memo: dict = {}

    def fix(e):
        if e.is_Pow:
            b, ex = e.args
            b = fix(b)
            if ex.is_Number and float(ex) == int(float(ex)) and abs(float(ex)) >= 2 and _compound(b):
                if b not in memo:
                    memo[b] = se.Symbol(f"{prefix}{len(memo)}")
                    new.append((memo[b], b))
                b = memo[b]
            return se.Pow(b, ex)
        if not e.args:
            return e
        return e.func(*[fix(a) for a in e.args])

    assigns = [(s, fix(e)) for s, e in assigns]
    outputs = [fix(e) for e in outputs]
    return new + assigns, outputs


def _input_names(code: Code) -> list:
    """The array names of the inputs ('q', 'v', ...), from their symbols 'q[0]', ..."""
    return [syms[0].name.split("[")[0] for syms in code.inputs]


def python_source(code: Code, name: str) -> str:
    """``code`` as the source of a Python function ``name(*inputs) -> list`` of its outputs."""
    lines = [f"def {name}({', '.join(_input_names(code))}):"]
    lines += [f"    {s.name} = {print_expr(e, 'py')}" for s, e in code.assignments]
    lines.append("    return [" + ", ".join(print_expr(e, "py") for e in code.outputs) + "]")
    return "\n".join(lines) + "\n"


def python_function(code: Code, name: str = "f"):
    """Compile ``code`` into a Python callable (for checks without a C compiler)."""
    import math
    scope = {"math": math}
    exec(compile(python_source(code, name), f"<generated {name}>", "exec"), scope)
    return scope[name]

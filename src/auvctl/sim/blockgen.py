"""SIMD block code generation from a CasADi SX Function's instruction list.

CasADi's own C generator emits scalar code (one vehicle per call).  Here the same
instruction list (``Function.instruction_id/input/output``) is written out with every
work variable widened to a block of ``LANES`` vehicles, so each instruction becomes
a short loop the C compiler turns into SIMD, and ``sin``/``cos`` map to glibc's
vector math library (libmvec).  The dynamics are still the model's expressions:
this is a second *printer* of one expression graph, not a second model.

Only the operations that appear in smooth rigid-body models are supported; an
unknown operation raises :class:`UnsupportedOp` and the caller falls back to
CasADi's scalar generator.
"""

from __future__ import annotations

import casadi as ca

LANES = 4


class UnsupportedOp(ValueError):
    """The Function uses an operation this printer does not know."""


_BIN = {
    ca.OP_ADD: "{a} + {b}",
    ca.OP_SUB: "{a} - {b}",
    ca.OP_MUL: "{a} * {b}",
    ca.OP_DIV: "{a} / {b}",
    ca.OP_FMIN: "({a} < {b} ? {a} : {b})",
    ca.OP_FMAX: "({a} > {b} ? {a} : {b})",
    ca.OP_POW: "pow({a}, {b})",
    ca.OP_CONSTPOW: "pow({a}, {b})",
    ca.OP_ATAN2: "atan2({a}, {b})",
    ca.OP_LT: "(double)({a} < {b})",
    ca.OP_LE: "(double)({a} <= {b})",
    ca.OP_EQ: "(double)({a} == {b})",
    ca.OP_NE: "(double)({a} != {b})",
    ca.OP_AND: "(double)({a} && {b})",
    ca.OP_OR: "(double)({a} || {b})",
    ca.OP_IF_ELSE_ZERO: "({a} ? {b} : 0.0)",
    ca.OP_COPYSIGN: "copysign({a}, {b})",
}
_UN = {
    ca.OP_ASSIGN: "{a}",
    ca.OP_NEG: "-{a}",
    ca.OP_SQ: "{a} * {a}",
    ca.OP_TWICE: "2.0 * {a}",
    ca.OP_INV: "1.0 / {a}",
    ca.OP_SQRT: "sqrt({a})",
    ca.OP_SIN: "sin({a})",
    ca.OP_COS: "cos({a})",
    ca.OP_TAN: "tan({a})",
    ca.OP_EXP: "exp({a})",
    ca.OP_LOG: "log({a})",
    ca.OP_FABS: "fabs({a})",
    ca.OP_TANH: "tanh({a})",
    ca.OP_ATAN: "atan({a})",
    ca.OP_NOT: "(double)(!{a})",
    ca.OP_SIGN: "(({a}) > 0 ? 1.0 : (({a}) < 0 ? -1.0 : 0.0))",
}


def _c_double(value: float) -> str:
    v = float(value)
    if v != v:
        return "NAN"
    if v in (float("inf"), float("-inf")):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return repr(v)


def block_kernel(fn: ca.Function, name: str, strides: list[int]) -> str:
    """C source of ``static void name(const double** in, double** out)``.

    ``in[i]`` / ``out[j]`` point at the first of ``LANES`` consecutive records; lane ``b``
    of input ``i`` nonzero ``k`` is ``in[i][strides_in[i] * b + k]`` (``strides`` lists
    input strides then output strides; a stride of 0 broadcasts one record to all lanes).
    """
    if not fn.is_a("SXFunction"):
        raise UnsupportedOp("block printer needs an SX Function")
    n_in = fn.n_in()
    lines = [
        f"static __attribute__((noinline)) void {name}(const double** in, double** out) {{",
        f"  double w[{fn.sz_w()}][{LANES}] __attribute__((aligned(64)));",
    ]
    loop = f'  _Pragma("omp simd") for (int b = 0; b < {LANES}; ++b) '
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        i_in = fn.instruction_input(k)
        i_out = fn.instruction_output(k)
        if op == ca.OP_INPUT:
            arg, nz = i_in
            s = strides[arg]
            lines.append(loop + f"w[{i_out[0]}][b] = in[{arg}][{s} * b + {nz}];")
        elif op == ca.OP_OUTPUT:
            res, nz = i_out
            s = strides[n_in + res]
            lines.append(loop + f"out[{res}][{s} * b + {nz}] = w[{i_in[0]}][b];")
        elif op == ca.OP_CONST:
            lines.append(loop + f"w[{i_out[0]}][b] = {_c_double(fn.instruction_constant(k))};")
        elif op in _BIN:
            expr = _BIN[op].format(a=f"w[{i_in[0]}][b]", b=f"w[{i_in[1]}][b]")
            lines.append(loop + f"w[{i_out[0]}][b] = {expr};")
        elif op in _UN:
            expr = _UN[op].format(a=f"w[{i_in[0]}][b]")
            lines.append(loop + f"w[{i_out[0]}][b] = {expr};")
        else:
            raise UnsupportedOp(f"CasADi operation id {op} is not supported by the block printer")
    lines.append("}")
    return "\n".join(lines) + "\n"

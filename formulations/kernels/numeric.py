"""Low-overhead numeric evaluation of CasADi Functions.

Calling a ``casadi.Function`` with numpy arrays costs tens of microseconds of
conversion per call, more than evaluating a small musculoskeletal model. Integrators
call the model thousands of times, so they go through :class:`NumericFunction`, which
uses CasADi's buffer API (preallocated input and output arrays, no conversion):
about 3 microseconds per call for ``kick_compliant``'s right-hand side instead of 37.
Compiled C versions of a form's functions are :mod:`formulations.kernels.library`.
"""

from __future__ import annotations

import numpy as np


class NumericFunction:
    """Evaluate a CasADi Function on float arrays; outputs come back as numpy arrays.

    Outputs listed in ``matrix_outputs`` come back as dense 2-D arrays (sparse ones are
    scattered into zeros by their sparsity pattern, so a 1x1 Jacobian is still 2-D); the
    others as 1-D arrays. The arrays are fresh copies, safe to keep.
    """

    def __init__(self, function, matrix_outputs=()):
        self.function = function
        self._buf, self._eval = function.buffer()
        self._args = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._res = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))
        self._out = []
        for i in range(function.n_out()):
            sp = function.sparsity_out(i)
            shape = (sp.size1(), sp.size2())
            if i not in matrix_outputs:
                if shape[1] != 1 or not sp.is_dense():
                    raise ValueError(f"NumericFunction: output {i} of {function.name()} is not a "
                                     f"dense column; list it in matrix_outputs")
                self._out.append(("vector", None))
            else:
                rows, cols = sp.get_triplet()
                self._out.append(("matrix", (shape, np.asarray(rows, dtype=int),
                                             np.asarray(cols, dtype=int))))
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"NumericFunction: input {i} of {function.name()} is sparse; "
                                 f"only dense inputs are supported")

    def csc(self, output: int, *args):
        """Output ``output`` (a matrix) as a ``scipy.sparse.csc_matrix`` in its own
        sparsity pattern (no dense scatter), from one evaluation at ``args``."""
        from scipy.sparse import csc_matrix

        for a, v in zip(self._args, args):
            a[:] = np.ravel(v, order="F")
        self._eval()
        sp = self.function.sparsity_out(output)
        return csc_matrix((self._res[output].copy(), np.asarray(sp.row()), np.asarray(sp.colind())),
                          shape=(sp.size1(), sp.size2()))

    def __call__(self, *args):
        for a, v in zip(self._args, args):
            a[:] = np.ravel(v, order="F")
        self._eval()
        out = []
        for r, (kind, info) in zip(self._res, self._out):
            if kind == "vector":
                out.append(r.copy())
            else:
                shape, rows, cols = info
                m = np.zeros(shape)
                m[rows, cols] = r
                out.append(m)
        return out[0] if len(out) == 1 else out

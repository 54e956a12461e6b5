"""A form's functions as compiled C: the C compiler and the library cache
(``compiler.py``), the kernels of a form and their loading (``library.py``, with
``msk_kernel.h``, the interface the C step loops and callbacks call), the polynomial paths
and RNEA pair products as table-driven C (``path_tables.py``, ``rnea_pairs.py``), and
low-overhead calls of CasADi Functions on the VM backend (``numeric.py``)."""

"""The method registry: every fixed-step method by name, and the one method-vs-form check.

:data:`METHODS` collects every :class:`~bench.methods.base.FixedStepMethod` subclass that
sets its own ``name`` in the family modules of :data:`FAMILIES`, in the order they are
defined there: a new method is its class (a tableau as class data) in its family's module,
and a new family is its module and one line in :data:`FAMILIES`. The tests parametrized
over :data:`METHODS` then measure its order, and both backends run it (a family without a
C step loop runs on the VM, saying so).
"""

from __future__ import annotations

import inspect

from . import dirk, explicit, mujoco, rosenbrock
from .base import FixedStepMethod, FormMismatchError

#: The family modules whose method classes make up the registry, in this order.
FAMILIES = (explicit, dirk, rosenbrock, mujoco)


def collect(modules) -> dict[str, type[FixedStepMethod]]:
    """name -> class of every method class defined in ``modules`` (with its own ``name``)."""
    out = {}
    for module in modules:
        for obj in vars(module).values():
            if (inspect.isclass(obj) and issubclass(obj, FixedStepMethod) and obj.__module__ == module.__name__
                    and obj.__dict__.get("name")):
                out[obj.name] = obj
    return out


#: Methods by name.
METHODS: dict[str, type[FixedStepMethod]] = collect(FAMILIES)


def method_class(name: str) -> type[FixedStepMethod]:
    """The method ``name``; ValueError naming the valid ones for an unknown name."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(METHODS)}")
    return METHODS[name]


def methods_for(form_kind: str) -> list[str]:
    """The methods that integrate forms of ``form_kind``, in registry order."""
    return [n for n, c in METHODS.items() if c.form_kind == form_kind]


def require_form(name: str, form_kind: str) -> type[FixedStepMethod]:
    """The method ``name`` if it integrates forms of ``form_kind``; else
    :class:`~bench.methods.base.FormMismatchError` naming the methods that would."""
    cls = method_class(name)
    if cls.form_kind != form_kind:
        k = cls.form_kind
        raise FormMismatchError(
            f"method {name!r} needs the {k} form (it integrates the {k} form), not the {form_kind} form; "
            f"build the {k} form, or use one of the methods for the {form_kind} form: "
            f"{', '.join(methods_for(form_kind)) or 'none'}")
    return cls


def get_integrator(name: str, form) -> FixedStepMethod:
    """The method ``name`` bound to ``form``; the form's kind is checked (:func:`require_form`)."""
    return require_form(name, getattr(form, "kind", None))(form)

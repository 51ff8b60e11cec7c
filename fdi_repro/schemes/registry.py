"""The registry of diagnosis schemes: every study reaches a scheme through it.

A registry maps a name to a *factory of configured schemes*: a callable that returns a
:class:`~fdi_repro.schemes.base.Scheme` (a class, or a :func:`functools.partial` of one with a
variant's settings).  :func:`get` ``(name, **params)`` calls the factory, so a registered
variant can be configured further (``get("paper", threshold="chi2", name="mine")``);
:func:`names` lists what is registered, in registration order (the order of the tables);
:func:`resolve` turns names and scheme objects into the schemes of a study.  The package's
schemes (:data:`fdi_repro.schemes.variants.BUILTIN`) are registered in :data:`SCHEMES`, the
default registry the module-level functions use.

Adding a scheme
---------------
Write the scheme in one file (a class with ``name``, ``description``, ``fit`` and ``run``; see
:mod:`fdi_repro.schemes.base`) and register it with one line::

    # my_schemes.py
    from fdi_repro.schemes.registry import register

    @dataclass(frozen=True)
    class Toy:
        name: str = "toy"
        description: str = "alarm while |r - y| exceeds a threshold"
        threshold: float = 0.5

        def fit(self, training, loop): ...
        def run(self, records, model): ...

    register(Toy)

``fdi-repro montecarlo --plugin my_schemes --variants paper toy`` imports ``my_schemes`` (any
importable module: on ``PYTHONPATH`` or installed), whose import registers ``toy``; in Python,
``import my_schemes`` before :func:`~fdi_repro.studies.montecarlo.run_montecarlo` does the same.
A registration is checked at once: the factory must build a scheme with no arguments, and a
name is registered once.  A Monte Carlo with ``workers > 1`` sends its schemes to spawned
processes, which import the module that defines them: it must be importable there too (on
``PYTHONPATH`` or installed, not ``__main__``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .base import Scheme
from .variants import BUILTIN

__all__ = ["Registry", "SCHEMES", "register", "get", "names", "resolve", "load_plugin"]

Factory = Callable[..., Any]


class Registry:
    """Named factories of configured schemes (see the module docstring).

    Parameters
    ----------
    entries : iterable of (str, callable)
        Initial ``(name, factory)`` pairs.
    """

    def __init__(self, entries: Iterable[tuple[str, Factory]] = ()) -> None:
        self._factories: dict[str, Factory] = {}
        for name, factory in entries:
            self.register(factory, name)

    def register(self, factory: Factory, name: str | None = None) -> Factory:
        """Register ``factory`` under ``name`` (default: the name of the scheme it builds with
        no arguments); returns ``factory`` (so it can decorate a class).

        Raises
        ------
        ValueError
            If the name is taken, or the factory does not build a scheme.
        """
        if not callable(factory):
            raise ValueError(f"factory must be callable, got {factory!r}")
        try:
            scheme = factory()
        except Exception as exc:
            raise ValueError(
                f"factory: {factory!r} must build a scheme with no arguments "
                f"({type(exc).__name__}: {exc})"
            ) from exc
        if not isinstance(scheme, Scheme):
            raise ValueError(
                f"factory: {factory!r} built a {type(scheme).__name__}, not a scheme (name, "
                "description, fit(training, loop), run(records, model))"
            )
        name = scheme.name if name is None else name
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        if name in self._factories:
            raise ValueError(f"name: a scheme {name!r} is already registered")
        self._factories[name] = factory
        return factory

    def get(self, name: str, /, **params: Any) -> Scheme:
        """The scheme ``name`` configured with ``params`` (its factory's keyword arguments).

        Raises
        ------
        ValueError
            For an unknown name (the message lists the registered ones).
        TypeError
            For parameters the factory does not take.
        """
        if name not in self._factories:
            raise ValueError(f"name: unknown scheme {name!r}; choose from {self.names()}")
        try:
            scheme = self._factories[name](**params)
        except TypeError as exc:
            raise TypeError(
                f"params: scheme {name!r} does not take {sorted(params)}: {exc}"
            ) from exc
        return scheme

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._factories)

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def __iter__(self) -> Iterator[str]:
        return iter(self._factories)

    def __len__(self) -> int:
        return len(self._factories)

    def resolve(
        self, schemes: str | Scheme | Iterable[str | Scheme], argument: str = "variants"
    ) -> tuple[Scheme, ...]:
        """Schemes from registry names and scheme objects, unique by name: the registered ones
        in registry order, then the others in the order given.

        Raises
        ------
        ValueError
            Naming ``argument`` (with the registered names) for an unknown name, an object that
            is not a scheme, a repeated name or an empty selection.
        """
        items = (
            [schemes] if isinstance(schemes, str) or isinstance(schemes, Scheme) else list(schemes)
        )
        if not items:
            raise ValueError(f"{argument} must name at least one scheme")
        objs: dict[str, Scheme] = {}
        for it in items:
            if isinstance(it, str):
                if it not in self._factories:
                    raise ValueError(
                        f"{argument}: unknown scheme {it!r}; choose from {self.names()}"
                    )
                s = self.get(it)
                key = it
            elif isinstance(it, Scheme):
                s, key = it, it.name
            else:
                raise ValueError(f"{argument}: {it!r} is neither a scheme nor a registered name")
            if key in objs:
                raise ValueError(f"{argument} must be unique, got {key!r} twice")
            objs[key] = s
        order = [n for n in self._factories if n in objs] + [n for n in objs if n not in self]
        return tuple(objs[n] for n in order)


#: The default registry: the package's schemes (:data:`fdi_repro.schemes.variants.BUILTIN`) and
#: those of imported plug-ins.
SCHEMES = Registry(BUILTIN)


def register(factory: Factory, name: str | None = None) -> Factory:
    """:meth:`Registry.register` of the default registry :data:`SCHEMES`."""
    return SCHEMES.register(factory, name)


def get(name: str, /, **params: Any) -> Scheme:
    """:meth:`Registry.get` of the default registry :data:`SCHEMES`."""
    return SCHEMES.get(name, **params)


def names() -> tuple[str, ...]:
    """:meth:`Registry.names` of the default registry :data:`SCHEMES`."""
    return SCHEMES.names()


def resolve(
    schemes: str | Scheme | Iterable[str | Scheme], argument: str = "variants"
) -> tuple[Scheme, ...]:
    """:meth:`Registry.resolve` of the default registry :data:`SCHEMES`."""
    return SCHEMES.resolve(schemes, argument)


def load_plugin(module: str) -> None:
    """Import ``module`` (a dotted name), whose import registers its schemes.

    Raises
    ------
    ValueError
        Naming ``plugin`` when the module cannot be imported.
    """
    if not isinstance(module, str) or not module.strip():
        raise ValueError(f"plugin must be a module name, got {module!r}")
    try:
        importlib.import_module(module.strip())
    except ImportError as exc:
        raise ValueError(f"plugin: cannot import {module!r}: {exc}") from exc

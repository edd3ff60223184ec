"""A small registry of pluggable parts: a name -> factory table per kind.

Each stage package owns one registry (planners in :mod:`uascollab.planning`, intention
models in :mod:`uascollab.perception`, human motion models in :mod:`uascollab.humans`,
vehicles in :mod:`uascollab.vehicle`, tracking controllers in :mod:`uascollab.control`).
A part is given as

* a **name** (from a scenario file or the command line): looked up in the table;
* a **class** or other factory (from Python): called with the stage's arguments;
* an **instance** (from Python): used as it is.

Third-party packages register parts without importing anything of ours at import time,
through an entry-point group (``uascollab.planners``, ``uascollab.intention_models``,
...): each entry point's name is the part's name and its object the factory. Entry
points are loaded lazily, the first time a name is looked up or the names are listed.

>>> reg = Registry("widget", "uascollab.widgets")
>>> reg.register("plain", dict)
>>> reg.names()
('plain',)
>>> reg.create("plain", a=1)
{'a': 1}
>>> reg.create("fancy")
Traceback (most recent call last):
...
uascollab.errors.RegistryError: unknown widget 'fancy'; choose from: plain
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from importlib.metadata import entry_points
from typing import Any, Generic, TypeVar

from uascollab.errors import PartTypeError, RegistryError, UascollabError

T = TypeVar("T")

Factory = Callable[..., Any]


def unknown_name_message(kind: str, name: object, names: Sequence[str]) -> str:
    """The message for a part's name that is not registered, listing the choices.

    Parameters
    ----------
    kind : str
        What the parts are (``"planner"``, ``"vehicle model"``).
    name : object
        The name given.
    names : sequence of str
        The registered names, in the order to list them.

    Returns
    -------
    str
        ``"unknown <kind> '<name>'; choose from: a, b, c"``.
    """
    return f"unknown {kind} {name!r}; choose from: {', '.join(names)}"


def check_registered(name: str, kind: str, names: Sequence[str]) -> str:
    """``name`` if it is one of ``names``; the scenario schema's check of a part's name.

    Parameters
    ----------
    name : str
        The name a scenario gives.
    kind : str
        What the parts are, for the message.
    names : sequence of str
        The registered names (a registry's ``names()``).

    Returns
    -------
    str
        ``name``, unchanged.

    Raises
    ------
    ValueError
        If ``name`` is not registered (:func:`unknown_name_message`); pydantic reports it
        as the field's problem.

    Examples
    --------
    >>> check_registered("plain", "widget", ("plain",))
    'plain'
    """
    if name not in names:
        raise ValueError(unknown_name_message(kind, name, names))
    return name


class Registry(Generic[T]):
    """A table ``name -> factory`` of one kind of part.

    Parameters
    ----------
    kind : str
        What the parts are, for messages (``"planner"``).
    group : str
        Entry-point group third parties register under (``"uascollab.planners"``).
    is_instance : callable, optional
        ``is_instance(obj) -> bool`` tells an already built part from a factory in
        :meth:`create`. Without it a class or other callable is a factory and anything
        else an instance.
    error : type of UascollabError, default RegistryError
        Raised for an unknown name (a stage passes its own error class, so callers
        that catch ``PlanningError`` keep working).
    """

    def __init__(
        self,
        kind: str,
        group: str,
        is_instance: Callable[[object], bool] | None = None,
        error: type[UascollabError] = RegistryError,
    ) -> None:
        self.kind = kind
        self.group = group
        self.error = error
        self._table: dict[str, Factory] = {}
        self._builtin: set[str] = set()
        self._broken: dict[str, str] = {}
        self._loaded = False
        self._is_instance = is_instance

    # -- registration ---------------------------------------------------------------
    def register(self, name: str, factory: Factory, *, replace: bool = False) -> None:
        """Register ``factory`` under ``name``.

        Raises
        ------
        RegistryError (or the stage's error class)
            If ``name`` is empty or not a string, ``factory`` is not callable, the
            name is taken and ``replace`` is false, or the name is a built-in part's
            (never replaced, ``replace`` or not: a scenario naming it would silently
            get another model; register yours under its own name).
        """
        if not isinstance(name, str) or not name.strip():
            raise RegistryError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if name != name.strip() or not name.isprintable():
            # "paper " or "recorded\n" would look like a built-in in every listing
            raise RegistryError(f"a {self.kind} name must be printable, without spaces "
                                f"around it, got {name!r}")
        if not callable(factory):
            raise RegistryError(
                f"{self.kind} {name!r}: the factory must be callable, got {factory!r}"
            )
        if name in self._builtin and self._table[name] is not factory:
            raise self.error(
                f"{self.kind} {name!r} is built in and cannot be replaced; register "
                f"yours under another name"
            )
        if name in self._table and not replace and self._table[name] is not factory:
            raise RegistryError(
                f"{self.kind} {name!r} is already registered; pass replace=True to override"
            )
        self._table[name] = factory

    def builtin(self, name: str, factory: Factory) -> None:
        """Register one of the package's own parts (listed first, never replaced)."""
        self.register(name, factory)
        self._builtin.add(name)

    def unregister(self, name: str) -> None:
        """Remove a name registered by :meth:`register` (built-in parts stay)."""
        if name in self._builtin:
            raise RegistryError(f"{self.kind} {name!r} is built in and cannot be removed")
        self._table.pop(name, None)

    # -- look-up --------------------------------------------------------------------
    def _load_entry_points(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for ep in entry_points(group=self.group):
            if ep.name in self._table:
                continue
            try:
                factory = ep.load()
            except Exception as exc:
                # A broken plug-in must not break every command: it is left out of the
                # choices, and asking for it by name says why.
                self._broken[ep.name] = (
                    f"{self.kind} {ep.name!r} (entry point {ep.value} of group "
                    f"{self.group!r}) failed to load: {type(exc).__name__}: {exc}"
                )
                continue
            if callable(factory):
                self.register(ep.name, factory)
            else:
                self._broken[ep.name] = (
                    f"{self.kind} {ep.name!r} (entry point {ep.value}) is not callable"
                )

    def names(self) -> tuple[str, ...]:
        """Every registered name: built-in parts first (in registration order), then
        the others sorted (CLI choices, ``--help``)."""
        self._load_entry_points()
        first = [n for n in self._table if n in self._builtin]
        rest = sorted(n for n in self._table if n not in self._builtin)
        return (*first, *rest)

    def __contains__(self, name: object) -> bool:
        self._load_entry_points()
        return name in self._table

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def get(self, name: str) -> Factory:
        """The factory registered as ``name``.

        Raises
        ------
        RegistryError
            For an unknown name; the message lists the choices.
        """
        self._load_entry_points()
        if isinstance(name, str) and name in self._broken and name not in self._table:
            raise self.error(self._broken[name])
        try:
            return self._table[name]
        except (KeyError, TypeError):
            raise self.error(unknown_name_message(self.kind, name, self.names())) from None

    def name_of(self, part: object) -> str | None:
        """The registered name of a factory or of an instance built by one, if any."""
        for n, f in self._table.items():
            if part is f or (isinstance(f, type) and type(part) is f):
                return n
        return None

    def create(self, spec: str | Factory | T, /, *args: Any, **kwargs: Any) -> T:
        """Build the part ``spec`` names: a name, a factory (class) or an instance.

        ``args`` and ``kwargs`` go to the factory; an instance is returned unchanged.
        """
        if isinstance(spec, str):
            factory = self.get(spec)
        elif isinstance(spec, type):
            factory = spec
        elif self._is_instance is not None and self._is_instance(spec):
            return spec  # type: ignore[return-value]
        elif callable(spec):
            factory = spec
        else:
            return spec
        part: T = factory(*args, **kwargs)
        return part

    def build(self, spec: str | Factory | T, method: str, /, *args: Any, **kwargs: Any) -> T:
        """:meth:`create`, then check that the part has the ``method`` of its interface.

        Raises
        ------
        PartTypeError
            If the object built (or given) has no callable ``method``.
        """
        part = self.create(spec, *args, **kwargs)
        if isinstance(part, type) or not callable(getattr(part, method, None)):
            raise PartTypeError(
                f"{self.kind} {spec!r} gave {part!r}, which has no {method}() method"
            )
        return part

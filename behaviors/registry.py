"""Behaviour discovery: this package's modules plus plug-ins from other installed packages.

A module of this package contributes behaviours by defining
``provide_behaviors() -> Iterable[BehaviorSpec]``. Another installed distribution
contributes through the entry-point group ``robocup_agent.behaviors``; an entry
point may load to a ``Behavior`` subclass (constructed as ``cls(options)``), a
``BehaviorSpec``, or a callable returning an iterable of ``BehaviorSpec``.
Nothing is registered globally: ``create_registry()`` builds a fresh registry.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import logging
import pkgutil
from dataclasses import dataclass
from typing import Iterable

from behaviors.base import Behavior, BehaviorFactory, BuildOptions

ENTRY_POINT_GROUP = "robocup_agent.behaviors"

log = logging.getLogger(__name__)


class UnknownBehavior(KeyError):
    """No behaviour of that name was discovered."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else "unknown behaviour"


@dataclass(frozen=True)
class BehaviorSpec:
    """A discoverable behaviour: its name, how to build it, where it came from."""

    name: str
    factory: BehaviorFactory
    description: str = ""
    source: str = ""
    learned: bool = False  # needs a model file (models/<name>_type<T>.onnx)


class BehaviorRegistry:
    """Name -> BehaviorSpec, built once by ``create_registry``."""

    def __init__(self, specs: Iterable[BehaviorSpec] = ()) -> None:
        self._specs: dict[str, BehaviorSpec] = {}
        for s in specs:
            self.add(s)

    def add(self, spec: BehaviorSpec) -> None:
        """Register ``spec``; a name already taken keeps its first provider (logged)."""
        if spec.name in self._specs:
            log.warning("behaviour %r from %s ignored: already provided by %s",
                        spec.name, spec.source, self._specs[spec.name].source)
            return
        self._specs[spec.name] = spec

    def names(self) -> list[str]:
        """Behaviour names, sorted."""
        return sorted(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def spec(self, name: str) -> BehaviorSpec:
        """The spec of behaviour ``name`` (``UnknownBehavior`` if none)."""
        try:
            return self._specs[name]
        except KeyError:
            raise UnknownBehavior(f"unknown behaviour {name!r}; available: {', '.join(self.names())}") from None

    def create(self, name: str, options: BuildOptions) -> Behavior:
        """A new instance of behaviour ``name`` for ``options.robot``."""
        return self.spec(name).factory(options)


def spec_for_class(cls: type[Behavior], source: str = "", learned: bool = False) -> BehaviorSpec:
    """A spec for a Behavior subclass whose constructor takes ``BuildOptions``."""
    if not cls.name:
        raise ValueError(f"{cls.__qualname__} has no name")
    return BehaviorSpec(cls.name, cls, cls.description or (cls.__doc__ or "").strip().split("\n")[0],
                        source or cls.__module__, learned)


def _specs_from_object(obj: object, source: str) -> list[BehaviorSpec]:
    if inspect.isclass(obj) and issubclass(obj, Behavior):
        return [spec_for_class(obj, source)]
    if isinstance(obj, BehaviorSpec):
        return [obj]
    if callable(obj):
        out = list(obj())  # type: ignore[operator]
        bad = [o for o in out if not isinstance(o, BehaviorSpec)]
        if bad:
            raise TypeError(f"returned {type(bad[0]).__name__}, expected BehaviorSpec")
        return out
    raise TypeError(f"loads to {type(obj).__name__}, expected a Behavior subclass, BehaviorSpec or provider")


def _package_specs(package: str) -> list[BehaviorSpec]:
    pkg = importlib.import_module(package)
    specs: list[BehaviorSpec] = []
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
        if info.name.startswith("_") or info.name in ("base", "registry"):
            continue
        mod = importlib.import_module(f"{package}.{info.name}")
        provider = getattr(mod, "provide_behaviors", None)
        if provider is not None:
            specs.extend(_specs_from_object(provider, mod.__name__))
    return specs


def _entry_point_specs(group: str) -> list[BehaviorSpec]:
    specs: list[BehaviorSpec] = []
    for ep in importlib.metadata.entry_points(group=group):
        source = f"entry point {ep.name} = {ep.value}"
        try:
            specs.extend(_specs_from_object(ep.load(), source))
        except Exception as e:  # a broken plug-in must not take the agent down
            log.warning("behaviour plug-in %s skipped: %s: %s", source, type(e).__name__, e)
    return specs


def create_registry(*, package: str = "behaviors", entry_points: bool = True,
                    group: str = ENTRY_POINT_GROUP) -> BehaviorRegistry:
    """Discover the behaviours of ``package`` and (optionally) of installed plug-ins."""
    specs = _package_specs(package)
    if entry_points:
        specs += _entry_point_specs(group)
    return BehaviorRegistry(specs)

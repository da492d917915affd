"""Griffe extension: a warning for every public name of the API reference that has no docstring.

mkdocstrings leaves an object without a docstring out of the page silently; this extension
makes it a griffe warning instead, which ``mkdocs build --strict`` turns into a failed build.

Checked, once the package is loaded: every name in ``<package>.__all__``, and in each module
of ``modules`` that exists (the ones with an API page) every public function and class (its
``__all__``, or the names it defines without a leading underscore), the module's own docstring,
and the public methods of those classes (a method that overrides a documented one of a base
class inherits its docstring, as ``help()`` shows it). Attributes are not checked: they are
described in the ``Attributes:`` section of their class or module docstring.

It also rewrites Sphinx roles (``:func:`evaluate` ``) in the docstrings as code spans, since
the Markdown of the site would show them as they are.

Options (mkdocs.yml): ``package`` (default ``robot_placement``), ``modules`` (a list of
submodule names).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

logger = griffe.get_logger("griffe_docstrings")

# Sphinx roles in our docstrings (":func:`evaluate`", ":class:`~robot_placement.Task`"), which
# Markdown would print as they are: shown as code instead.
SPHINX_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const):`~?\.?([^`]+)`")


def _plain_roles(obj: Any) -> None:
    if obj.is_alias:
        return
    if obj.docstring is not None and ":" in obj.docstring.value:
        obj.docstring.value = SPHINX_ROLE.sub(r"`\1`", obj.docstring.value)
    for member in obj.members.values():
        if not member.is_alias:
            _plain_roles(member)


def _inherits_docstring(cls: griffe.Class, name: str) -> bool:
    try:
        bases = cls.mro()
    except Exception:  # an unresolvable base: do not guess
        return False
    return any(name in base.members and base.members[name].docstring for base in bases)


class MissingDocstrings(griffe.Extension):
    """Warn about public functions, classes and methods without a docstring."""

    def __init__(self, package: str = "robot_placement", modules: list[str] | None = None) -> None:
        super().__init__()
        self.package = package
        self.modules = list(modules or [])
        self.missing: list[str] = []

    def _target(self, obj: Any) -> Any:
        if obj.is_alias:
            try:
                return obj.final_target
            except Exception:  # an external alias (e.g. numpy): not ours to document
                return None
        return obj

    def _check(self, obj: Any, path: str, seen: set[str]) -> None:
        obj = self._target(obj)
        if obj is None or obj.path in seen or not obj.path.startswith(self.package):
            return
        seen.add(obj.path)
        if not (obj.is_function or obj.is_class):
            return
        if not obj.docstring:
            parent = obj.parent
            if not (
                obj.is_function and parent is not None and parent.is_class and _inherits_docstring(parent, obj.name)
            ):
                self.missing.append(f"{path} ({obj.kind.value}, {obj.relative_filepath}:{obj.lineno})")
        if obj.is_class:
            for name, member in obj.members.items():
                if name.startswith("_") or member.is_alias or not member.is_function:
                    continue
                self._check(member, f"{path}.{name}", seen)

    def _check_module(self, mod: Any, seen: set[str]) -> None:
        if not mod.docstring:
            self.missing.append(f"{mod.path} (module, {mod.relative_filepath})")
        exports = {str(e) for e in (mod.exports or [])}
        for name, member in mod.members.items():
            if exports:
                public = name in exports
            else:  # no __all__: the names the module defines itself, without a leading underscore
                public = not name.startswith("_") and not member.is_alias
            if public and (member.is_alias or not member.is_module):  # an alias is resolved in _check
                self._check(member, f"{mod.path}.{name}", seen)

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if pkg.name != self.package:
            return
        _plain_roles(pkg)
        self.missing = []
        seen: set[str] = set()
        for name in sorted(str(e) for e in (pkg.exports or [])):
            if name not in pkg.members:
                self.missing.append(f"{pkg.path}.{name} (listed in __all__ but not defined)")
                continue
            member = pkg.members[name]
            if not member.is_alias and member.is_module and name in member.members:
                # `from .optimize import optimize`: griffe keeps the submodule under that name;
                # __all__ means the function of the same name inside it
                member = member.members[name]
            self._check(member, f"{pkg.path}.{name}", seen)
        for mod in self.modules:
            module = pkg
            for part in mod.split("."):  # a dotted name: a submodule of a subpackage (views.plots)
                member = module.members.get(part) if module is not None else None
                module = member if member is not None and not member.is_alias and member.is_module else None
            if module is not None:
                self._check_module(module, seen)
        for item in self.missing:
            logger.warning(f"no docstring: {item}; the API reference would leave it out")

"""``rosidl_generator_py`` without its code generator (standard library only).

The first message or service a process uses imports ``rosidl_generator_py`` for its
``import_type_support``; the package's ``__init__`` also imports its code generator
(``generate_py_impl``: the IDL parser, lark and empy), which no running node needs. Upstream
already treats the generator as optional (an ``ImportError`` of it is only logged). Every process
of a graph paid for it: about 0.1 s of a core each (measured on this host: a process that made a
node and a publisher took 0.63 s, 0.53 s with this), four to six processes a run.

:func:`install` puts the package in ``sys.modules`` with only ``import_type_support``; its other
names (``generate_py``) still load, on first use, from the real modules.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType
from typing import Any

_NAME = 'rosidl_generator_py'


def install() -> None:
    """Make ``rosidl_generator_py`` the light package (nothing when it is imported already or absent)."""
    if _NAME in sys.modules:
        return
    try:
        spec = importlib.util.find_spec(_NAME)
    except (ImportError, ValueError):
        return
    if spec is None or spec.submodule_search_locations is None:
        return
    package = ModuleType(_NAME, 'rosidl_generator_py: import_type_support only (rtht_common.rosidl_light)')
    package.__spec__ = spec
    package.__path__ = list(spec.submodule_search_locations)
    package.__file__ = spec.origin

    def __getattr__(name: str) -> Any:  # noqa: N807 - a module's attribute hook
        if name == 'generate_py':
            return importlib.import_module(f'{_NAME}.generate_py_impl').generate_py
        raise AttributeError(f'module {_NAME!r} has no attribute {name!r}')

    package.__getattr__ = __getattr__  # type: ignore[method-assign]
    sys.modules[_NAME] = package
    try:
        package.import_type_support = importlib.import_module(  # type: ignore[attr-defined]
            f'{_NAME}.import_type_support_impl').import_type_support
    except ImportError:
        del sys.modules[_NAME]  # not the package this expects: the real one, as before

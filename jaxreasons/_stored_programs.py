"""Traced programs kept on disk, so that a later process skips tracing and lowering too.

JAX's persistent compilation cache (:mod:`jaxreasons._compile_cache`) keeps compiled
programs, but it is keyed by the lowered module: every process still traces the Python of a
program and lowers it before it can look the compiled one up, and for a planner scene that
costs seconds. :func:`stored` wraps a public entry point's ``jax.jit`` function: while the
compilation cache is on, the first call with a given shape exports the program
(``jax.export``, StableHLO) into the same folder, and a later process deserialises it
instead of tracing it; the compile itself is then a hit in the compilation cache.

An entry's key covers everything its trace depends on: the function (and, for one defined
outside the package, the SHA-256 of its own file), the SHA-256 of every source file of the
package, the versions of Python, JAX, jaxlib, NumPy and ml_dtypes, the
backend, JAX's tracing configuration (x64 and the rest), the static arguments, and the
structure, shapes, dtypes and weak types of the traced arguments. The structure includes the
reason functions a scenario carries, with their closures' values, so a reason built with
other constants is another program. A call the key cannot describe (a function defined
outside the package, an object it has no canonical form for, a traced argument under the
caller's own transformation) runs the plain ``jax.jit`` function, as it would without the
store. Entries are checksummed and written atomically by the compilation cache's folder, so
a damaged one is removed and never used, and they count toward its size bound.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import importlib.metadata
import inspect
import sys
import threading
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxreasons import _compile_cache

_FORMAT = b"jaxreasons-program-1\n"
_PACKAGE = Path(__file__).resolve().parent
_MEMORY_LIMIT = 256


class _Unkeyable(Exception):
    """The key cannot describe this call: it runs the plain jit function."""


@functools.cache
def _environment() -> str:
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    versions = [f"python {sys.version_info[:3]}"]
    for name in ("jax", "jaxlib", "numpy", "ml_dtypes"):
        try:
            versions.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{name} -")
    versions.append(f"backend {jax.default_backend()}")
    return digest.hexdigest() + "|" + "|".join(versions)


def _file_digest(fn: Callable) -> str | None:
    """The SHA-256 of the file that defines ``fn``; ``None`` where it cannot be read (the
    program is then never stored)."""
    try:
        return hashlib.sha256(Path(inspect.getfile(fn)).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def _type_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _own(module: str | None) -> bool:
    return module is not None and (module == "jaxreasons" or module.startswith("jaxreasons."))


def _canon_function(fn: types.FunctionType) -> str:
    if not _own(fn.__module__):
        raise _Unkeyable(f"{fn.__module__}.{fn.__qualname__}")
    cells = tuple(cell.cell_contents for cell in (fn.__closure__ or ()))
    return (
        f"fn:{fn.__module__}.{fn.__qualname__}"
        f"|{canonical(cells)}|{canonical(fn.__defaults__)}|{canonical(fn.__kwdefaults__)}"
    )


def canonical(obj: Any, depth: int = 0) -> str:
    """A text that two objects share exactly when a trace cannot tell them apart (as far as
    this module knows); raises ``_Unkeyable`` for an object it has no canonical form for."""
    if depth > 64:
        raise _Unkeyable("nesting")
    deeper = depth + 1
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        return f"{type(obj).__name__}:{obj!r}"
    if isinstance(obj, enum.Enum):
        return f"enum:{_type_name(type(obj))}.{obj.name}"
    if isinstance(obj, (tuple, list)):
        inner = ",".join(canonical(item, deeper) for item in obj)
        return f"{_type_name(type(obj))}({inner})"
    if isinstance(obj, (set, frozenset)):
        return f"set({','.join(sorted(canonical(item, deeper) for item in obj))})"
    if isinstance(obj, np.ndarray | np.generic):
        array = np.asarray(obj)
        if array.dtype == object:
            raise _Unkeyable("object array")
        digest = hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()
        return f"ndarray:{array.dtype.str}{array.shape}:{digest}"
    if isinstance(obj, np.dtype):
        return f"dtype:{obj.str}"
    if isinstance(obj, functools.partial):
        return (
            f"partial({canonical(obj.func, deeper)}|{canonical(obj.args, deeper)}"
            f"|{canonical(obj.keywords, deeper)})"
        )
    if isinstance(obj, types.FunctionType):
        return _canon_function(obj)
    if isinstance(obj, type):
        if not (_own(obj.__module__) or obj.__module__ == "builtins"):
            raise _Unkeyable(_type_name(obj))
        return f"type:{_type_name(obj)}"
    own_key = getattr(type(obj), "_program_key", None)
    if callable(own_key):
        return f"{_type_name(type(obj))}<{canonical(own_key(obj), deeper)}>"
    if dataclasses.is_dataclass(obj) and _own(type(obj).__module__):
        fields = ",".join(
            f"{field.name}={canonical(getattr(obj, field.name), deeper)}"
            for field in dataclasses.fields(obj)
            if field.compare
        )
        return f"{_type_name(type(obj))}{{{fields}}}"
    if type(obj) is dict:
        items = sorted((canonical(k, deeper), canonical(v, deeper)) for k, v in obj.items())
        return f"dict({','.join(f'{k}:{v}' for k, v in items)})"
    raise _Unkeyable(_type_name(type(obj)))


def _canon_tree(treedef) -> str:
    data = treedef.node_data()
    if data is None:
        return "*"
    node_type, aux = data
    children = ",".join(_canon_tree(child) for child in treedef.children())
    return f"{_type_name(node_type)}[{canonical(aux)}]({children})"


def _aval(leaf: Any) -> tuple:
    aval = getattr(leaf, "aval", None)  # jax arrays (and tracers)
    if aval is not None and not isinstance(leaf, jax.core.Tracer):
        return (aval.shape, aval.dtype, aval.weak_type)
    if isinstance(leaf, jax.core.Tracer):
        raise _Unkeyable("traced argument")
    if isinstance(leaf, np.ndarray | np.generic):
        return (leaf.shape, leaf.dtype, False)
    if isinstance(leaf, bool | int | float | complex):
        return ((), type(leaf), True)
    raise _Unkeyable(_type_name(type(leaf)))


_CONTEXTS: dict[tuple, tuple | None] = {}


def _trace_context() -> tuple:
    """JAX's tracing configuration, with the empty axis environment of a top-level call
    written as text; raises ``_Unkeyable`` under named axes or a mesh."""
    from jax._src import config

    context = config.trace_context()
    if context not in _CONTEXTS:
        _CONTEXTS[context] = _plain_context(context)
    kept = _CONTEXTS[context]
    if kept is None:
        raise _Unkeyable("trace context")
    return kept


def _plain_context(context: tuple) -> tuple | None:
    plain = (type(None), bool, int, float, str, tuple, enum.Enum)
    kept: list = []
    for item in context:
        if isinstance(item, plain):
            kept.append(item)
        elif type(item).__name__ == "AxisEnv" and not any(
            getattr(item, name, True)
            for name in ("axis_sizes", "spmd_axis_names", "explicit_mesh_axis_names")
        ):
            kept.append("AxisEnv()")  # no named axes: not under vmap, shard_map or a mesh
        else:
            return None
    return tuple(kept)


def _out_spec(treedef) -> str:
    """The output's structure as text: tuples, lists, ``None`` and arrays (what the entry
    points return)."""
    data = treedef.node_data()
    if data is None:
        return "*"
    node_type, _ = data
    inner = ",".join(_out_spec(child) for child in treedef.children())
    if node_type is tuple:
        return f"({inner})"
    if node_type is list:
        return f"[{inner}]"
    if node_type is type(None):
        return "N"
    raise _Unkeyable(f"output {_type_name(node_type)}")


def _parse_spec(spec: str):
    """The treedef that :func:`_out_spec` wrote as ``spec``."""
    pos = 0

    def node():
        nonlocal pos
        head = spec[pos]
        pos += 1
        if head == "*":
            return 0
        if head == "N":
            return None
        close = {"(": ")", "[": "]"}[head]
        children = []
        while spec[pos] != close:
            children.append(node())
            if spec[pos] == ",":
                pos += 1
        pos += 1
        return tuple(children) if head == "(" else children

    example = node()
    if pos != len(spec):
        raise ValueError("trailing text in an output structure")
    return jax.tree.structure(example)


class StoredProgram:
    """A public entry point's ``jax.jit`` function, run from a stored export where one fits
    (see the module's docstring); call it as the jit function."""

    def __init__(self, jitted: Callable, static_argnames: tuple[str, ...]):
        self.jitted = jitted
        self.static_argnames = static_argnames
        wrapped = inspect.unwrap(jitted)
        self.signature = inspect.signature(wrapped)
        unknown = set(static_argnames) - set(self.signature.parameters)
        if unknown:  # a misspelt name would silently run every call as the plain function
            raise TypeError(f"{wrapped.__qualname__} has no parameters {sorted(unknown)}")
        self._names = tuple(
            name
            for name, parameter in self.signature.parameters.items()
            if parameter.kind in (parameter.POSITIONAL_ONLY, parameter.POSITIONAL_OR_KEYWORD)
        )
        if len(self._names) != len(self.signature.parameters):
            self._names = ()  # keyword-only or variadic parameters: always bind
        self._defaults = {
            name
            for name, parameter in self.signature.parameters.items()
            if parameter.default is not parameter.empty
        }
        self.name = f"{wrapped.__module__}.{wrapped.__qualname__}"
        # the package's source is in every key; a function from elsewhere adds its file's
        self._source = "" if _own(wrapped.__module__) else _file_digest(wrapped)
        self._memory: dict[Any, Callable] = {}
        self._lock = threading.Lock()
        functools.update_wrapper(self, wrapped)

    def __call__(self, *args, **kwargs):
        store = _compile_cache.program_store()
        if store is None or jax.config.jax_disable_jit or self._source is None:
            return self.jitted(*args, **kwargs)
        arguments = self._arguments(args, kwargs)
        static = {k: v for k, v in arguments.items() if k in self.static_argnames}
        dynamic = {k: v for k, v in arguments.items() if k not in self.static_argnames}
        leaves, treedef = jax.tree.flatten(dynamic)
        try:
            avals = tuple(_aval(leaf) for leaf in leaves)
            memory_key = (treedef, avals, tuple(sorted(static.items())), _trace_context())
            hash(memory_key)
        except (_Unkeyable, TypeError):
            return self.jitted(*args, **kwargs)
        program = self._memory.get(memory_key)
        if program is None:
            program = self._load_or_export(store, memory_key, static, treedef, leaves)
            with self._lock:
                if len(self._memory) >= _MEMORY_LIMIT:
                    self._memory.clear()
                self._memory[memory_key] = program
        return program(*leaves)

    def _arguments(self, args: tuple, kwargs: dict) -> dict:
        names = self._names
        rest = names[len(args) :]
        if names and not kwargs and len(args) <= len(names) and self._defaults.issuperset(rest):
            arguments = dict(zip(names, args, strict=False))
            for name in rest:
                arguments[name] = self.signature.parameters[name].default
            return arguments
        bound = self.signature.bind(*args, **kwargs)
        bound.apply_defaults()
        return bound.arguments

    def _key(self, memory_key, static, treedef) -> str:
        _, avals, _, context = memory_key
        shapes = [(tuple(shape), np.dtype(dtype).str, weak) for shape, dtype, weak in avals]
        text = "\n".join(
            (
                self.name,
                self._source or "",
                _environment(),
                canonical(context),
                canonical(tuple(sorted(static.items()))),
                _canon_tree(treedef),
                repr(shapes),
            )
        )
        short = self.name.rsplit(".", 1)[-1].strip("_")
        return f"jaxreasons-program-{short}-{hashlib.sha256(text.encode()).hexdigest()}"

    def _load_or_export(self, store, memory_key, static, treedef, leaves) -> Callable:
        try:
            key = self._key(memory_key, static, treedef)
        except _Unkeyable:
            return self._plain(treedef, static)
        raw = store.get(key)
        if raw is not None and raw.startswith(_FORMAT):
            try:
                head, body = raw[len(_FORMAT) :].split(b"\n", 1)
                exported = jax.export.deserialize(bytearray(body))
                return self._from_export(exported, _parse_spec(head.decode()))
            except Exception:  # an entry this JAX cannot read: export again below
                pass
        out_tree: list = []

        def traced_for_store(*flat_leaves):
            arguments = jax.tree.unflatten(treedef, flat_leaves)
            out = self.jitted(**arguments, **static)
            out_leaves, tree = jax.tree.flatten(out)
            out_tree.append(tree)
            return out_leaves

        try:
            exported = jax.export.export(jax.jit(traced_for_store))(*leaves)
            entry = _FORMAT + _out_spec(out_tree[0]).encode() + b"\n" + exported.serialize()
        except Exception:
            # Not exportable, or an error in the inputs: the plain jit function runs the
            # call and raises that error itself.
            return self._plain(treedef, static)
        store.put(key, bytes(entry))
        return self._from_export(exported, out_tree[0])

    def _plain(self, treedef, static) -> Callable:
        def run(*flat_leaves):
            return self.jitted(**jax.tree.unflatten(treedef, flat_leaves), **static)

        return run

    @staticmethod
    def _from_export(exported, out_tree) -> Callable:
        call = jax.jit(exported.call)

        def run(*flat_leaves):
            return jax.tree.unflatten(out_tree, call(*flat_leaves))

        return run


def stored(jitted: Callable, static_argnames: tuple[str, ...] = ()) -> StoredProgram:
    """``jitted`` (a ``jax.jit`` function with these static arguments), run from the program
    store while the compilation cache is on."""
    return StoredProgram(jitted, tuple(static_argnames))

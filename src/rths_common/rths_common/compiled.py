"""The physics modules' own functions compiled with numba: the fast engine runs the models' equations, not a copy.

`compiled(func)` rebuilds a pure function (`types.FunctionType` on its very ``__code__``) with
each physics function it names replaced by that function compiled the same way, recursively,
and gives numba's nopython dispatcher of the rebuilt function. The physics modules stay plain
Python (`math` only, no numba, no numpy) and remain the one place of each equation; a package
joins by its name in `PHYSICS` (the Stewart platform's and the supervisor's have, for the rig's
kernel).

Numba's own disk cache would know a changed callee in another module only by that module's file
stamp of the function it compiled first; here the one cached dispatcher per root (the kernel)
is stamped with `digest`, a hash of every function it reaches (bytecode, constants, and the value
of every global they read) and of this module: any change to an equation, a constant or this
helper compiles afresh, and an unchanged tree loads in a fraction of a second.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from types import CodeType, FunctionType, ModuleType
from typing import Any, cast

import numba
from numba import types
from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator
from numba.core.dispatcher import Dispatcher
from numba.extending import overload

PHYSICS = ('rths_common', 'rths_num', 'rths_exp', 'rths_npc', 'rths_comp', 'rths_transfer', 'rths_stewart',
           'rths_safety', 'rths_engine')
"""The packages whose functions `compiled` compiles where a compiled function names them."""
DIGEST_ATTRIBUTE = '_rths_digest'

_libm_remainder = types.ExternalFunction('remainder', types.float64(types.float64, types.float64))


@overload(math.remainder)
def _remainder(x: Any, y: Any) -> Callable[[Any, Any], float]:  # noqa: ANN401 - numba's types
    """math.remainder for numba, which lacks it: C's remainder(), the same exact IEEE remainder.

    Inside (|x| < |y|/2, y/2 exact) the remainder is x itself: answered without the call.
    """
    def impl(x: Any, y: Any) -> float:  # noqa: ANN401 - the same parameters as the typing function's
        if abs(x) < 0.5 * abs(y):
            return x  # type: ignore[no-any-return]
        remainder: float = _libm_remainder(x, y)  # type: ignore[assignment]  # numba's stub says Signature
        return remainder
    return impl


def is_physics(value: object) -> bool:
    """A plain Python function defined in one of the `PHYSICS` packages."""
    return isinstance(value, FunctionType) and value.__module__.split('.')[0] in PHYSICS


def _codes(code: CodeType) -> Iterator[CodeType]:
    """The code object and those nested in it (comprehensions, lambdas)."""
    yield code
    for const in code.co_consts:
        if isinstance(const, CodeType):
            yield from _codes(const)


def callees(func: FunctionType) -> dict[str, FunctionType]:
    """The physics functions ``func`` calls by a global name (as its module binds them now)."""
    names = sorted({name for code in _codes(func.__code__) for name in code.co_names})
    return {name: value for name in names if isinstance(value := func.__globals__.get(name), FunctionType)
            and is_physics(value)}


def _code_digest(code: CodeType) -> str:
    parts = [code.co_code.hex(), repr(code.co_names), repr(code.co_varnames), repr(code.co_freevars),
             f'{code.co_argcount},{code.co_kwonlyargcount},{code.co_flags}']
    parts += [_code_digest(c) if isinstance(c, CodeType) else repr(c) for c in code.co_consts]
    return hashlib.sha256('\n'.join(parts).encode()).hexdigest()


def digest(func: FunctionType) -> str:
    """A hash of what compiling ``func`` depends on, the stamp of its cache.

    The code of ``func`` and of every physics function it reaches, the value of every global
    they read (constants by repr, modules by name), and the source of this module.
    """
    lines = [hashlib.sha256(Path(__file__).read_bytes()).hexdigest()]
    seen: set[CodeType] = set()

    def visit(f: FunctionType) -> None:
        if f.__code__ in seen:
            return
        seen.add(f.__code__)
        lines.append(f'{f.__module__}.{f.__qualname__} {_code_digest(f.__code__)}')
        for name in sorted({n for code in _codes(f.__code__) for n in code.co_names}):
            if name not in f.__globals__:
                continue  # an attribute's name, a builtin or a local
            value = f.__globals__[name]
            if is_physics(value):
                lines.append(f'  {name} -> {value.__module__}.{value.__qualname__}')
                visit(value)
            elif isinstance(value, ModuleType):
                lines.append(f'  {name} = module {value.__name__}')
            else:
                lines.append(f'  {name} = {type(value).__qualname__} {value!r}')

    visit(func)
    return hashlib.sha256('\n'.join(lines).encode()).hexdigest()


class _DigestLocator(_CacheLocator):
    """Numba's cache in the package's __pycache__, fresh only for the same `digest` (not a file's stamp)."""

    def __init__(self, py_func: FunctionType, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._digest = str(getattr(py_func, DIGEST_ATTRIBUTE))
        self._path = str(Path(py_file).parent / '__pycache__')

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return self._digest

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func: FunctionType, py_file: str) -> _DigestLocator | None:
        if not hasattr(py_func, DIGEST_ATTRIBUTE):
            return None
        locator = cls(py_func, py_file)
        try:
            locator.ensure_cache_path()  # type: ignore[no-untyped-call]
        except OSError:  # not writable: compiled anew in each process
            return None
        return locator


class _DigestCacheImpl(CompileResultCacheImpl):
    _locator_classes: list[type[object]] = [_DigestLocator]  # noqa: RUF012 - numba's class attribute


class _DigestCache(FunctionCache):
    _impl_class = _DigestCacheImpl


_COMPILED: dict[tuple[CodeType, bool], Dispatcher] = {}


def compiled(func: Callable[..., Any], cache: bool = False, inline: bool = True) -> Dispatcher:
    """``func`` in numba's nopython mode, each physics function it calls compiled likewise (once per function).

    With ``inline``, the callees are inlined into their callers in numba's own IR (``inline='always'``:
    the compiled code is as if written in one piece); without, each is a function of its own, which
    LLVM may inline in turn: a large tree (the rig's loop) then compiles in a fraction of the time.
    With ``cache``, the compiled code, the callees' included, is kept on disk under `digest`.
    """
    if not isinstance(func, FunctionType):
        raise TypeError(f'{func!r} is not a plain Python function')
    done = _COMPILED.get((func.__code__, inline))
    if done is not None:
        return done
    namespace = dict(func.__globals__)
    for name, callee in callees(func).items():
        namespace[name] = compiled(callee, inline=inline)
    clone = FunctionType(func.__code__, namespace, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__, clone.__module__, clone.__doc__ = func.__qualname__, func.__module__, func.__doc__
    dispatcher = cast(Dispatcher, numba.njit(clone) if cache or not inline else numba.njit(inline='always')(clone))
    if cache:
        setattr(clone, DIGEST_ATTRIBUTE, digest(func) if inline else f'{digest(func)} calls')
        with contextlib.suppress(RuntimeError):  # no writable place for the cache: compiled in each process
            dispatcher._cache = _DigestCache(clone)  # type: ignore[attr-defined,no-untyped-call]
    _COMPILED[func.__code__, inline] = dispatcher
    return dispatcher


def compiled_tree(dispatcher: Dispatcher) -> dict[str, Dispatcher]:
    """``dispatcher`` and every function compiled into it, by the 'module.name' of the function compiled."""
    ours = {id(d): d for d in _COMPILED.values()}
    tree: dict[str, Dispatcher] = {}
    pending = [dispatcher]
    while pending:
        current = pending.pop()
        clone = current.py_func
        tree[f'{clone.__module__}.{clone.__name__}'] = current
        for name in {n for code in _codes(clone.__code__) for n in code.co_names}:
            callee = ours.get(id(clone.__globals__.get(name)))
            if callee is not None and f'{callee.py_func.__module__}.{callee.py_func.__name__}' not in tree:
                pending.append(callee)
    return tree

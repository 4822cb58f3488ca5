"""The package's one exception hierarchy (dlcc_pin.errors), checked on the classes and on the
source: every class exported, rooted in DlccError and a built-in, attributes declared; no bare
built-in errors raised, shape errors raised as ShapeError, caught messages never rewritten."""

from __future__ import annotations

import ast
import inspect
import pickle
from pathlib import Path

import pytest

import dlcc_pin
from dlcc_pin import errors

PACKAGE = Path(dlcc_pin.__file__).resolve().parent
SOURCES = sorted(PACKAGE.rglob("*.py"))
BUILTIN_BASES = (ValueError, KeyError, RuntimeError, OSError, ImportError)


def _classes() -> dict[str, type]:
    return {
        name: cls
        for name, cls in vars(errors).items()
        if inspect.isclass(cls)
        and issubclass(cls, BaseException)
        and cls.__module__ == errors.__name__
    }


def _trees():
    for path in SOURCES:
        yield path.relative_to(PACKAGE.parent), ast.parse(path.read_text(), str(path))


def test_every_error_class_is_exported_and_rooted() -> None:
    classes = _classes()
    assert len(classes) >= 20
    assert sorted(errors.__all__) == sorted(classes), "errors.__all__ lists exactly its classes"
    assert dlcc_pin.__all__ == sorted(dlcc_pin.__all__)
    for name, cls in classes.items():
        assert name in dlcc_pin.__all__ and getattr(dlcc_pin, name) is cls, name
        if issubclass(cls, Warning):
            assert issubclass(cls, UserWarning), name
            continue
        assert issubclass(cls, errors.DlccError), name
        # callers can catch generically: a built-in besides Exception (python-control's habit)
        assert cls is errors.DlccError or issubclass(cls, BUILTIN_BASES), name


def test_error_attributes_are_declared() -> None:
    """Every ``self.x = ...`` in an error class is a class-level annotation of it or a base."""
    tree = ast.parse(Path(errors.__file__).read_text())
    classes = _classes()
    checked = 0
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        declared = set()
        for base in classes[node.name].__mro__:
            declared |= set(vars(base).get("__annotations__", {}))
        for sub in ast.walk(node):
            if isinstance(sub, ast.Attribute) and isinstance(sub.ctx, ast.Store):
                if isinstance(sub.value, ast.Name) and sub.value.id == "self":
                    assert sub.attr in declared, f"{node.name}.{sub.attr} is not declared"
                    checked += 1
    assert checked >= 20
    assert "type: ignore[attr-defined]" not in "".join(p.read_text() for p in SOURCES)


def test_no_bare_builtin_errors_are_raised() -> None:
    bare = {"ValueError", "RuntimeError", "Exception", "KeyError", "TypeError"}
    found = []
    for rel, tree in _trees():
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id in bare:
                    found.append(f"{rel}:{node.lineno} raise {exc.id}")
    assert not found, found


def test_shape_messages_are_shape_errors() -> None:
    """A raise whose message says "expected shape" raises ShapeError, except where a caught
    ShapeError is translated into the scenario field it came from (``raise ... from exc``)."""
    found = []
    for rel, tree in _trees():
        translated = {
            id(r)
            for h in ast.walk(tree)
            if isinstance(h, ast.ExceptHandler)
            and isinstance(h.type, ast.Name)
            and h.type.id == "ShapeError"
            for r in ast.walk(h)
            if isinstance(r, ast.Raise) and r.cause is not None
        }
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call)):
                continue
            if id(node) in translated:
                continue
            func = node.exc.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            text = " ".join(
                c.value
                for c in ast.walk(node.exc)
                if isinstance(c, ast.Constant) and isinstance(c.value, str)
            )
            if "expected shape" in text and name != "ShapeError":
                found.append(f"{rel}:{node.lineno} {name}")
    assert not found, found


def test_caught_messages_are_never_rewritten() -> None:
    """No ``exc.args = ...``: context goes to :meth:`DlccError.located` instead."""
    found = [
        f"{rel}:{node.lineno}"
        for rel, tree in _trees()
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and isinstance(node.ctx, ast.Store)
        and node.attr == "args"
    ]
    assert not found, found


def test_located_keeps_type_attributes_and_message() -> None:
    exc = errors.UnknownNameError("frame", "nope", ["ee", "link2"])
    same = exc.located("a.toml: [robot.ee_frame] ").located("run: ")
    assert same is exc and isinstance(exc, KeyError)
    assert (
        str(exc)
        == "run: a.toml: [robot.ee_frame] unknown frame 'nope'; valid frame names: ee, link2"
    )
    assert exc.args == ("unknown frame 'nope'; valid frame names: ee, link2",)
    assert exc.valid == ["ee", "link2"]
    shape = errors.ShapeError("q", (3,), (2,)).located("scenario: ")
    assert str(shape) == "scenario: q: expected shape (3,), found (2,)"
    back = pickle.loads(pickle.dumps(shape))  # dask workers send errors back pickled
    assert str(back) == str(shape) and back.expected == (3,)
    with pytest.raises(ValueError, match=r"\[tol\] must be"):
        raise errors.ProblemDefinitionError("must be > 0", "tol", 0.0)
    assert issubclass(errors.ProblemDefinitionError, errors.ParameterError)

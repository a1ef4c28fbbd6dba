"""The layout of the package: the old module paths work for one release and warn, and
no module of the package imports one of them."""

from __future__ import annotations

import subprocess
import sys

import pytest

MOVED = {
    "wetgran.run": "wetgran.simulate.run",
    "wetgran.guard": "wetgran.simulate.guard",
    "wetgran.packing": "wetgran.simulate.packing",
    "wetgran.analysis": "wetgran.analyse.timeseries",
    "wetgran.balance": "wetgran.analyse.balance",
    "wetgran.ladder": "wetgran.analyse.ladder",
    "wetgran.trajectory": "wetgran.analyse.trajectory",
    "wetgran.stress": "wetgran.reduce.stress",
    "wetgran.fitting": "wetgran.reduce.offsets",
    "wetgran.records": "wetgran.results.schema",
}
"""Old path -> new path of every module that moved (``wetgran.fitting``: split into
``wetgran.reduce.offsets`` and ``wetgran.reduce.scaling``; ``wetgran.records``: into
``wetgran.results.schema`` and ``wetgran.results.read``)."""

SPLIT = {"wetgran.fitting": "wetgran.reduce.scaling", "wetgran.records": "wetgran.results.read"}
"""Old path -> the further module that holds the rest of its names."""


def _python(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter: a module warns at its first import only."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)


def test_no_module_of_the_package_imports_an_old_path() -> None:
    code = f"""
import importlib, pkgutil, warnings
warnings.filterwarnings("error", message="wetgran[.]", category=DeprecationWarning)
import wetgran
for info in pkgutil.walk_packages(wetgran.__path__, "wetgran."):
    if info.name not in {sorted(MOVED)!r}:
        importlib.import_module(info.name)
"""
    res = _python(code)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize(("old", "new"), sorted(MOVED.items()))
def test_an_old_path_warns_and_hands_on_the_same_objects(old: str, new: str) -> None:
    code = f"""
import importlib, warnings
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    old = importlib.import_module({old!r})
new = importlib.import_module({new!r})
assert any(issubclass(w.category, DeprecationWarning) and {new!r} in str(w.message)
           for w in caught), [str(w.message) for w in caught]
same = [name for name in new.__all__ if name != "run_ladder"]
assert same and all(getattr(old, name) is getattr(new, name) for name in same)
assert set(new.__all__) <= set(old.__all__)
rest = {SPLIT.get(old)!r}
if rest is not None:
    rest = importlib.import_module(rest)
    assert all(getattr(old, name) is getattr(rest, name) for name in rest.__all__)
    assert set(rest.__all__) <= set(old.__all__)
"""
    res = _python(code)
    assert res.returncode == 0, res.stderr


MOVED_NAMES = {"wetgran.measure": ("wetgran.results.schema",
                                   ("Measurement", "PhaseDiagram", "json_safe"))}
"""Module that stays -> where some of its names went, and those names."""


@pytest.mark.parametrize(("old", "moved"), sorted(MOVED_NAMES.items()))
def test_a_moved_name_warns_and_the_rest_does_not(old: str,
                                                   moved: tuple[str, tuple[str, ...]]) -> None:
    new, names = moved
    code = f"""
import importlib, warnings
warnings.simplefilter("error", DeprecationWarning)
old = importlib.import_module({old!r})
new = importlib.import_module({new!r})
stays = [getattr(old, name) for name in old.__all__]  # no warning
for name in {names!r}:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = getattr(old, name)
    assert value is getattr(new, name)
    assert any(issubclass(w.category, DeprecationWarning) and {new!r} in str(w.message)
               for w in caught), [str(w.message) for w in caught]
"""
    res = _python(code)
    assert res.returncode == 0, res.stderr

"""Shared set-up of the module's tests: a private cache folder (distance
fields and tables, shared by the module and the command line), the scenes
and the `cannula` executable (CANNULA_EXE, set by ctest)."""

import atexit
import os
import pathlib
import shutil
import tempfile

import pytest

_cache = tempfile.mkdtemp(prefix="cannula-pytest-cache-")
os.environ["CANNULA_FIELD_CACHE"] = _cache
atexit.register(shutil.rmtree, _cache, True)

SOURCE = pathlib.Path(os.environ.get("CANNULA_SOURCE_DIR",
                                     pathlib.Path(__file__).resolve().parents[2]))
EXAMPLE = SOURCE / "assets" / "example" / "example.json"


@pytest.fixture(scope="session")
def example_path():
    return EXAMPLE


@pytest.fixture(scope="session")
def cannula_exe():
    exe = pathlib.Path(os.environ.get("CANNULA_EXE", SOURCE / "build" / "cannula"))
    if not exe.is_file():
        pytest.skip(f"no cannula executable at {exe} (set CANNULA_EXE)")
    return exe

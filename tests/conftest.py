import importlib
import os
from types import ModuleType

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def in_ci() -> bool:
    """Whether the tests run under CI (`CI` set to anything but empty, 0, false or no)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require_extra(module: str, install: str) -> ModuleType:
    """Import `module` of an optional extra, or skip the caller (a test module at import, or a
    test) when it is missing, saying how to `install` it; under CI (`in_ci`) a missing extra
    fails instead, as the browser test's missing chromium does, so CI cannot pass by skipping."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        message = f"{module} is missing ({exc}); install it with {install}"
        if in_ci():
            pytest.fail(f"{message}; under CI a missing extra fails", pytrace=False)
        pytest.skip(message, allow_module_level=True)

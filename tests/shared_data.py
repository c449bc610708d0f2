"""Things some tests need from outside the repository (../shared/ beside the checkout, Debian's
chromium): skipped with the reason on a developer machine without them, a failure in CI
(environment variable CI set), where .ci/run provides them."""
import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared"
CONFORMANCE = SHARED / "mcap-conformance"


def require(path: Path, what: str) -> Path:
    """Return ``path`` if it exists; otherwise skip the test, or fail it under CI."""
    if not path.exists():
        msg = f"{what} not present at {path}"
        if os.environ.get("CI"):
            pytest.fail(f"{msg} (required in CI)")
        pytest.skip(msg)
    return path

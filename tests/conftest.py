import sys
from pathlib import Path

# tests/ on sys.path so test modules can `from synth import rigid_boom_log`
sys.path.insert(0, str(Path(__file__).resolve().parent))

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"

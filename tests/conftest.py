import sys
from pathlib import Path

# Lets test modules import the shared hypothesis strategies as ``strategies``.
sys.path.insert(0, str(Path(__file__).parent))

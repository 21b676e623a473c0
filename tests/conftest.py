"""Suite-wide settings.

Native kernel libraries (flexarm.native) are off for the suite and for the processes it starts,
so that every test runs the Numba dispatchers it names and none leaves a builder running
behind it; tests/test_native.py switches them on where it checks them."""

import os

os.environ["FLEXARM_NATIVE"] = "0"
